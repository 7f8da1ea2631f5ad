"""The network's element laws, written once for every formulation.

Like ``mgflow.devices``, each law is plain real arithmetic on its arguments (complex
quantities as (real, imaginary) pairs), so the same function evaluates numpy arrays (the
Newton power flow), CasADi symbols (the EOPF's NLP, the time-domain model) and, to come,
the stationary-frame switched model and the frequency scan. Every law takes the angular
speed w at which its reactances are seen, in p.u. of omega*: nu for phasors at the
network frequency, the frame's speed for the synchronous dq frame (where d/dt adds to
it), 0 for a stationary frame, f/f* for an impedance scan at frequency f. Values are in
p.u.; x_pu and b_pu are the reactance and susceptance at omega*.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

Pair = tuple[Any, Any]  # (real part, imaginary part)


def series_impedance(r_pu: Any, x_pu: Any, w_pu: Any) -> Pair:
    """Z = r + j w x of a series RL element (a line, a feeder, an RL load)."""
    return r_pu, w_pu * x_pu


def series_admittance(r_pu: Any, x_pu: Any, w_pu: Any) -> Pair:
    """Y = 1 / Z of a series RL element (an impedance load: 1 / (r + j nu x))."""
    re, im = series_impedance(r_pu, x_pu, w_pu)
    # |Z|^2 / scale, which cannot overflow where |Z|^2 would (an impedance of 1e300); the
    # scale cancels, so the value and every derivative are those of re / |Z|^2.
    scale = abs(re) + abs(im)
    d = re * (re / scale) + im * (im / scale)
    return re / scale / d, -im / scale / d


def capacitor_admittance(b_pu: Any, w_pu: Any) -> Pair:
    """Y = j w b of a capacitance (half of a line's charging, a filter capacitor)."""
    return 0.0, w_pu * b_pu


def shunt_admittance(g_pu: Any, b_pu: Any, w_pu: Any) -> Pair:
    """Y = g + j B(w) of a bus shunt, whose susceptance at omega* b follows its sign: a
    capacitor's (b > 0) B = w b, a reactor's (b < 0, an inductance: 1 / (j w L) = j b / w)
    B = b / w. b is data (numbers), w may be a symbol; w > 0 (a reactor has no admittance
    at w = 0: the stationary frame carries it as a state or not at all)."""
    capacitive, inductive = _signed_parts(b_pu)
    return g_pu, w_pu * capacitive + inductive / w_pu


def shunt_admittance_derivative(b_pu: Any, w_pu: Any) -> Any:
    """dB/dw of ``shunt_admittance`` (its conductance does not depend on w)."""
    capacitive, inductive = _signed_parts(b_pu)
    return capacitive - inductive / (w_pu * w_pu)


def _signed_parts(b_pu: Any) -> Pair:
    """(max(b, 0), min(b, 0)) by arithmetic, for numbers, numpy arrays and CasADi matrices."""
    magnitude = abs(b_pu)
    return 0.5 * (b_pu + magnitude), 0.5 * (b_pu - magnitude)


class BranchParts(NamedTuple):
    """The four admittances of a branch's two-port, I_f = y_ff V_f + y_ft V_t and
    I_t = y_tf V_f + y_tt V_t, each as a (real, imaginary) pair."""

    ff: Pair
    ft: Pair
    tf: Pair
    tt: Pair


def charging_at_ends(b_pu: Any, tap_re: Any, tap_im: Any) -> Pair:
    """(from, to) susceptance at omega* of a branch's charging as seen from its two nodes:
    half of b at each end of the series element, the from half behind the ideal
    transformer t = tap_re + j tap_im (so b / (2 |t|^2) at the from node)."""
    return 0.5 * b_pu / (tap_re * tap_re + tap_im * tap_im), 0.5 * b_pu


def pi_two_port(g_s: Any, b_s: Any, y_from: Pair, y_to: Pair, tap_re: Any, tap_im: Any) -> BranchParts:
    """A π: the series admittance g_s + j b_s, the shunts y_from and y_to at its two ends
    (y_from as the from node sees it, behind the transformer) and an ideal transformer
    t = tap_re + j tap_im at the from end; y_tt = y_s + y_to, y_ff = y_s / |t|^2 + y_from,
    y_ft = -y_s / conj(t), y_tf = -y_s / t."""
    tap2 = tap_re * tap_re + tap_im * tap_im
    c, s = tap_re / tap2, tap_im / tap2  # 1 / conj(t) = c + j s
    return BranchParts(
        ff=(g_s / tap2 + y_from[0], b_s / tap2 + y_from[1]),
        ft=(-(g_s * c - b_s * s), -(g_s * s + b_s * c)),
        tf=(-(g_s * c + b_s * s), -(b_s * c - g_s * s)),
        tt=(g_s + y_to[0], b_s + y_to[1]),
    )


def branch_two_port(r_pu: Any, x_pu: Any, b_pu: Any, tap_re: Any, tap_im: Any, w_pu: Any) -> BranchParts:
    """MATPOWER's branch (a line ``model: pi`` or ``short``, a feeder): a series RL element
    with half the charging b at each end and an ideal transformer t = ratio e^{j shift} =
    tap_re + j tap_im at the from end (``pi_two_port``)."""
    g_s, b_s = series_admittance(r_pu, x_pu, w_pu)
    b_from, b_to = charging_at_ends(b_pu, tap_re, tap_im)
    return pi_two_port(g_s, b_s, capacitor_admittance(b_from, w_pu), capacitor_admittance(b_to, w_pu), tap_re, tap_im)


class UniformLine(NamedTuple):
    """A uniform line's exact equivalent π at w and its d/dw (complex arrays)."""

    z_series: Any
    y_half: Any
    dz_series: Any
    dy_half: Any


# Below this |theta^2| the hyperbolic ratios are their Taylor series (to theta^6), which
# the closed forms lose to cancellation; the series' first omitted term is below 1e-17.
_SERIES_THETA2 = 1e-3


def uniform_line(r_pu: Any, x_pu: Any, b_pu: Any, w_pu: Any) -> UniformLine:
    """The telegrapher's equations solved exactly for a line of total series r + j w x and
    total shunt j w b (x and b at omega*, spread uniformly along it): with theta^2 = z y,
    the equivalent π has Z' = z sinh(theta) / theta and, at each end,
    Y'/2 = (y / 2) tanh(theta / 2) / (theta / 2); at theta -> 0 it is the lumped π.
    Complex numpy arithmetic (the hyperbolic functions of a complex argument), for the
    formulations that evaluate numbers: the power flow and the scan."""
    r, x, b, w = (np.asarray(v, dtype=float) for v in (r_pu, x_pu, b_pu, w_pu))
    z, y = r + 1j * w * x, 1j * w * b
    u = z * y
    du = 1j * (x * y + z * b)  # d(z y)/dw
    small = np.abs(u) < _SERIES_THETA2
    safe = np.where(small, 1.0, u)
    theta = np.sqrt(safe)
    q = theta / 2.0
    sinh_ratio = np.where(small, 1 + u / 6 + u**2 / 120 + u**3 / 5040, np.sinh(theta) / theta)
    d_sinh = np.where(small, 1 / 6 + u / 60 + u**2 / 1680, (np.cosh(theta) - sinh_ratio) / (2 * safe))
    tanh_ratio = np.where(small, 1 - u / 12 + u**2 / 120 - 17 * u**3 / 20160, np.tanh(q) / q)
    d_tanh = np.where(small, -1 / 12 + u / 60 - 17 * u**2 / 6720, (q / np.cosh(q) ** 2 - np.tanh(q)) / (8 * q**3))
    return UniformLine(
        z_series=z * sinh_ratio,
        y_half=0.5 * y * tanh_ratio,
        dz_series=1j * x * sinh_ratio + z * d_sinh * du,
        dy_half=0.5j * b * tanh_ratio + 0.5 * y * d_tanh * du,
    )


def distributed_two_port(r_pu: Any, x_pu: Any, b_pu: Any, tap_re: Any, tap_im: Any, w_pu: Any) -> BranchParts:
    """A line ``model: distributed``: its exact equivalent π (``uniform_line``) behind the
    from end's transformer (``pi_two_port``)."""
    line = uniform_line(r_pu, x_pu, b_pu, w_pu)
    y_s = 1.0 / line.z_series
    tap2 = tap_re * tap_re + tap_im * tap_im
    y_h = line.y_half
    return pi_two_port(y_s.real, y_s.imag, (y_h.real / tap2, y_h.imag / tap2), (y_h.real, y_h.imag), tap_re, tap_im)


def power_admittance(v_abs2: Any, p_pu: Any, q_pu: Any) -> Pair:
    """The admittance that draws P + jQ at |v|^2 = v_abs2: conj(S) / |v|^2 (a power load
    as the time domain carries it; at |v| = 1, P - jQ)."""
    return p_pu / v_abs2, -q_pu / v_abs2


def power_current(v_re: Any, v_im: Any, p_pu: Any, q_pu: Any) -> Pair:
    """The current that carries P + jQ at the voltage v: conj(S / v) = (P - jQ) v / |v|^2
    (a pq source, a constant-power element)."""
    scale = 1.0 / (v_re * v_re + v_im * v_im)
    return (p_pu * v_re + q_pu * v_im) * scale, (p_pu * v_im - q_pu * v_re) * scale
