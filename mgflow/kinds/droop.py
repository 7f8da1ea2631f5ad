"""The droop unit (``control: droop``): P = p_set + (omega* - omega) / kp, thesis eq. 2.30.

Its P law reads the network's frequency nu = omega / omega*, an unknown of a droop-only island.
"""

from __future__ import annotations

from typing import Any

from mgflow import devices
from mgflow.kinds import line_models
from mgflow.kinds.unit_base import NU, UnitKind


def p_law(nu: Any, nu_ref: Any, p_set_pu: Any, g_f: Any) -> Any:
    """Thesis eq. 2.30 in p.u.: P = p_set + g_f (1 - nu) (nu_ref = 1, omega*)."""
    return p_set_pu + g_f * (nu_ref - nu)


def p_derivative(nu: Any, nu_ref: Any, p_set_pu: Any, g_f: Any) -> Any:
    """dP/dnu of ``p_law``."""
    return -g_f


def gain(kp_rad_s_w: Any, omega_nom_rad_s: float, ki_w: float, s_base_va: float) -> Any:
    return devices.frequency_gain_pu(kp_rad_s_w, omega_nom_rad_s, s_base_va)


def frequency(p_pu: Any, p_set_pu: Any, mp_pu: Any, u_w_rad_s: Any, omega_rad_s: float) -> Any:
    """Eq. 2.30 solved for the frequency; no restoration acts on it."""
    return devices.droop_frequency_pu(p_pu, p_set_pu, mp_pu)


def voltage_reference(q_pu: Any, v_set_pu: Any, q_set_pu: Any, nq_pu: Any, u_v_pu: Any) -> Any:
    """Eq. 2.31 solved for the voltage; no restoration acts on it."""
    return devices.droop_voltage_reference_pu(q_pu, v_set_pu, q_set_pu, nq_pu, 0.0)


KIND = UnitKind(
    "droop",
    0,
    "P = p_set + (omega* - omega) / kp",
    (),
    NU,
    p_law,
    p_derivative,
    gain,
    studies=line_models.ALL_STUDIES,
    frequency=frequency,
    voltage_reference=voltage_reference,
)
