"""Device laws in per unit, written once for every formulation.

Each law is plain arithmetic on its arguments, so the same function evaluates numpy arrays
(Newton power flow, where the derivatives are the gains below) and symbolic CasADi
expressions (optimal power flow, where CasADi differentiates it).

The units' and loads' steady-state laws live with their kinds (``mgflow.kinds``). Droop gains
are turned into per-unit sensitivities:
  frequency gain  g_f = omega* / (kp S_base)      p.u. power per p.u. frequency
  angle gain      g_a = ki_w / (kp S_base)        p.u. power per radian of delta_m
  voltage gain    g_q = V_base / (kq S_base)      p.u. reactive power per p.u. voltage
"""

from __future__ import annotations

import cmath
import math
from typing import Any


def frequency_gain_pu(kp_rad_s_w: Any, omega_nom_rad_s: float, s_base_va: float) -> Any:
    return omega_nom_rad_s / (kp_rad_s_w * s_base_va)


def angle_gain_pu(kp_rad_s_w: Any, ki_w: float, s_base_va: float) -> Any:
    return ki_w / (kp_rad_s_w * s_base_va)


def voltage_gain_pu(kq_v_var: Any, v_base_v: Any, s_base_va: float) -> Any:
    return v_base_v / (kq_v_var * s_base_va)


def droop_frequency_pu(p_pu: Any, p_set_pu: Any, slope_pu: Any) -> Any:
    """eq. 2.30 solved for the frequency, as a unit's controller computes it from the
    measured P: nu = 1 - slope (P - p_set), slope = 1 / g_f."""
    return 1.0 - slope_pu * (p_pu - p_set_pu)


def droop_voltage_reference_pu(q_pu: Any, v_set_pu: Any, q_set_pu: Any, slope_pu: Any, u_v_pu: Any = 0.0) -> Any:
    """eq. 2.31 / 2.41 solved for the voltage, as a unit's controller computes its
    reference from the measured Q: V = V* + u_v - slope (Q - q_set), slope = 1 / g_q."""
    return v_set_pu + u_v_pu - slope_pu * (q_pu - q_set_pu)


def restoration_pi(error: Any, integral: Any, kp: Any, ki: Any) -> Any:
    """The secondary control's PI (thesis eq. 1.7-1.8): u = kp e + ki int(e), for the
    frequency (e = omega* - omega measured, rad/s; u_w in rad/s) and for each voltage
    controller (e = V_ref - |V|, p.u.; u_v in p.u.)."""
    return kp * error + ki * integral


def secondary_u_w_rad_s(delta_m_rad: Any, angle0_rad: float, ki_w: float) -> Any:
    """Thesis eq. 2.37: the frequency restoration in steady state, where the error is zero
    and its integral is the angle the measured bus has fallen behind the frame turning at
    omega*, delta_m0 - delta_m."""
    return restoration_pi(0.0, angle0_rad - delta_m_rad, 0.0, ki_w)


def efficiency(p_in_kw: Any, a1: float, a0: float, b1: float, b0: float) -> Any:
    """Thesis eq. 3.3: eta = (a1 P_in + a0) / (P_in^2 + b1 P_in + b0), P_in in kW."""
    return (a1 * p_in_kw + a0) / (p_in_kw**2 + b1 * p_in_kw + b0)


def efficiency_residual(p_in_kw: Any, p_out_kw: Any, a1: float, a0: float, b1: float, b0: float) -> Any:
    """eq. 3.3 multiplied by its denominator, zero where P_out = eta(P_in) P_in:
    P_out (P_in^2 + b1 P_in + b0) - (a1 P_in + a0) P_in (a polynomial: no division in an NLP)."""
    return p_out_kw * (p_in_kw**2 + b1 * p_in_kw + b0) - (a1 * p_in_kw + a0) * p_in_kw


def efficiency_from_output(p_out_kw: Any, a1: float, a0: float, b1: float, b0: float) -> Any:
    """Thesis eq. 3.4: eta for a given P_out, the larger root of
    eta^2 + eta (b1/b0 P_out - a0/b0) + P_out^2/b0 - a1/b0 P_out = 0."""
    b = b1 / b0 * p_out_kw - a0 / b0
    c = p_out_kw**2 / b0 - a1 / b0 * p_out_kw
    return (-b + (b**2 - 4.0 * c) ** 0.5) / 2.0


def half_dc_pu(v_dc_v: Any, v_base_v: Any) -> Any:
    """v_dc / 2 in p.u. of the phase peak sqrt(2/3) V_base (V_base line-to-line RMS): the
    scale of a two-level leg, on which alpha-beta vectors are amplitude-invariant."""
    return 0.5 * v_dc_v / (v_base_v * (2.0 / 3.0) ** 0.5)


def spwm_harmonic_pu(order: int, m_f: int, m_index: float, half_dc: float) -> float:
    """The alpha-axis amplitude (signed, its phase n theta of the reference's angle theta
    left out) of harmonic ``order`` = m m_f + n of a leg with symmetric regular-sampled
    sine-triangle PWM, the pulse centred half a carrier after its sample (the switched
    model's law): (4 / (q pi)) (v_dc / 2) J_n(q pi M / 2) sin(eps) for n even, cos(eps) for
    n odd, q = order / m_f, eps = order pi / (2 m_f); 0 where n is a multiple of 3 (zero
    sequence: not in alpha-beta). Valid within the sideband groups (|n| <= 5), where the
    pulse sums do not alias."""
    from scipy.special import jv

    n = order - m_f * round(order / m_f)
    if n % 3 == 0:
        return 0.0
    q, eps = order / m_f, order * math.pi / (2 * m_f)
    delay = math.sin(eps) if n % 2 == 0 else math.cos(eps)
    return float(4.0 / (q * math.pi) * half_dc * jv(n, q * math.pi * m_index / 2.0) * delay)


def spwm_sideband_pu(
    order: int, m_f: int, m_index: float, half_dc: float, reference_rad: float, carrier_rad: float
) -> complex:
    """The alpha-axis phasor of sideband ``order`` = m m_f + n of a bridge whose reference is
    at angle reference_rad and whose carrier runs carrier_rad (radians of its own period)
    late: ``spwm_harmonic_pu`` times e^{j (n reference_rad - m carrier_rad)}. A late carrier
    is the whole PWM shifted by carrier_rad / omega_c with the reference held back as much,
    so the carrier's m-th multiple takes -m carrier_rad and the reference's n-th nothing
    more than n reference_rad. Left out: the half-carrier delay's e^{-j order pi / m_f} and
    its sign, common to every bridge on one carrier ratio."""
    m = round(order / m_f)
    n = order - m * m_f
    amplitude = spwm_harmonic_pu(order, m_f, m_index, half_dc)
    return complex(amplitude * cmath.exp(1j * (n * reference_rad - m * carrier_rad)))


# (offsets about odd multiples of the carrier, about even ones) of SPWM's characteristic
# sidebands: m_f +- 2, m_f +- 4; 2 m_f +- 1, 2 m_f +- 5
SIDEBAND_OFFSETS = ((2, 4), (1, 5))
# The smallest carrier ratio whose sidebands each lie nearer their own carrier multiple than
# any other (so that every order above 1 is one group's, and n of spwm_harmonic_pu is the
# sideband's): the largest offset below m_f / 2. Below it m_f - 4, 2 m_f - 5 reach the
# fundamental and below (m_f of 1 to 5), two groups' sidebands fall on one order (7, 9) or
# a sideband is nearer the next multiple than its own (6, 8, 10).
MIN_M_F = 2 * max(max(offsets) for offsets in SIDEBAND_OFFSETS) + 1


def switching_bands(m_f: int, multiples: int = 3) -> list[tuple[int, int]]:
    """(carrier multiple, harmonic order) of SPWM's characteristic sidebands: m_f +- 2,
    m_f +- 4 about odd multiples of the carrier, 2 m_f +- 1, 2 m_f +- 5 about even ones."""
    bands = []
    for k in range(1, multiples + 1):
        for offset in SIDEBAND_OFFSETS[(k + 1) % 2]:
            bands += [(k, k * m_f - offset), (k, k * m_f + offset)]
    return sorted(bands, key=lambda band: band[1])


def phase_modulation(ref_re: Any, ref_im: Any, half_dc: Any) -> tuple[Any, Any, Any]:
    """(m_a, m_b, m_c): the three phases of the alpha-beta voltage reference, per v_dc / 2."""
    b = -0.5 * ref_re + 0.5 * 3.0**0.5 * ref_im
    c = -0.5 * ref_re - 0.5 * 3.0**0.5 * ref_im
    return ref_re / half_dc, b / half_dc, c / half_dc


def bridge_voltage_pu(leg_a: Any, leg_b: Any, leg_c: Any, half_dc: Any) -> tuple[Any, Any]:
    """The alpha-beta voltage of a three-wire two-level bridge whose legs are at leg * v_dc / 2
    (leg = +-1 switched, m averaged); the common mode drops out, so legs at phase_modulation
    give back the reference."""
    return (2.0 / 3.0) * half_dc * (leg_a - 0.5 * (leg_b + leg_c)), half_dc * (leg_b - leg_c) / 3.0**0.5
