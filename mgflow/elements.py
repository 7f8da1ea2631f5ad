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

Pair = tuple[Any, Any]  # (real part, imaginary part)


def pair_product(a: Pair, b: Pair) -> Pair:
    """a b of two complex numbers given as (real, imaginary) pairs."""
    return a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]


def pair_quotient(a: Pair, b: Pair) -> Pair:
    """a / b of two complex numbers given as (real, imaginary) pairs."""
    d = b[0] * b[0] + b[1] * b[1]
    return (a[0] * b[0] + a[1] * b[1]) / d, (a[1] * b[0] - a[0] * b[1]) / d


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


def series_admittance_derivative(r_pu: Any, x_pu: Any, w_pu: Any) -> Pair:
    """dY/dw of ``series_admittance``: -j x / Z^2 = -j x Y^2."""
    g, b = series_admittance(r_pu, x_pu, w_pu)
    return x_pu * (g * b + b * g), -(x_pu * (g * g - b * b))


def capacitor_admittance(b_pu: Any, w_pu: Any) -> Pair:
    """Y = j w b of a capacitance (half of a line's charging, a filter capacitor)."""
    return 0.0, w_pu * b_pu


def capacitor_admittance_derivative(b_pu: Any) -> Pair:
    """dY/dw of ``capacitor_admittance``."""
    return 0.0, b_pu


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


def power_admittance(v_abs2: Any, p_pu: Any, q_pu: Any) -> Pair:
    """The admittance that draws P + jQ at |v|^2 = v_abs2: conj(S) / |v|^2 (a power load
    as the time domain carries it; at |v| = 1, P - jQ)."""
    return p_pu / v_abs2, -q_pu / v_abs2


def power_current(v_re: Any, v_im: Any, p_pu: Any, q_pu: Any) -> Pair:
    """The current that carries P + jQ at the voltage v: conj(S / v) = (P - jQ) v / |v|^2
    (a pq source, a constant-power element)."""
    scale = 1.0 / (v_re * v_re + v_im * v_im)
    return (p_pu * v_re + q_pu * v_im) * scale, (p_pu * v_im - q_pu * v_re) * scale
