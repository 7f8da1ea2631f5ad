"""The hierarchical unit (``control: hierarchical``): droop with the secondary frequency
restoration, P = p_set + u_w / kp, u_w = -ki_w (delta_m - delta_m0), thesis eq. 2.39.

Its P law reads delta_m, the angle of the restoration's measured bus, behind the frame turning
at omega* (the secondary control holds the frequency at omega*).
"""

from __future__ import annotations

from typing import Any

from mgflow import devices
from mgflow.kinds import line_models
from mgflow.kinds.unit_base import DELTA_M, UnitKind


def p_law(delta_m_rad: Any, angle0_rad: Any, p_set_pu: Any, g_a: Any) -> Any:
    """Thesis eq. 2.39 in p.u.: P = p_set - g_a (delta_m - delta_m0)."""
    return p_set_pu - g_a * (delta_m_rad - angle0_rad)


def p_derivative(delta_m_rad: Any, angle0_rad: Any, p_set_pu: Any, g_a: Any) -> Any:
    """dP/d delta_m of ``p_law``."""
    return -g_a


def gain(kp_rad_s_w: Any, omega_nom_rad_s: float, ki_w: float, s_base_va: float) -> Any:
    return devices.angle_gain_pu(kp_rad_s_w, ki_w, s_base_va)


def frequency(p_pu: Any, p_set_pu: Any, mp_pu: Any, u_w_rad_s: Any, omega_rad_s: float) -> Any:
    """Thesis eq. 1.9: the droop's frequency plus the frequency restoration's output."""
    return devices.droop_frequency_pu(p_pu, p_set_pu, mp_pu) + u_w_rad_s / omega_rad_s


def voltage_reference(q_pu: Any, v_set_pu: Any, q_set_pu: Any, nq_pu: Any, u_v_pu: Any) -> Any:
    """Eq. 2.41 solved for the voltage: the droop's plus its voltage controller's output (0
    where none drives it)."""
    return devices.droop_voltage_reference_pu(q_pu, v_set_pu, q_set_pu, nq_pu, 0.0 if u_v_pu is None else u_v_pu)


KIND = UnitKind(
    "hierarchical",
    1,
    "droop with the secondary's restoration",
    (),
    DELTA_M,
    p_law,
    p_derivative,
    gain,
    # The EOPF chooses droop settings: the restoration would undo them.
    studies=line_models.ALL_STUDIES - {line_models.EOPF},
    frequency=frequency,
    voltage_reference=voltage_reference,
)
