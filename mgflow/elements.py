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


def shunt_admittance(g_pu: Any, b_pu: Any, w_pu: Any) -> Pair:
    """Y = g + j w b of a shunt (a bus shunt, half of a line's charging)."""
    return g_pu, w_pu * b_pu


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


def branch_two_port(r_pu: Any, x_pu: Any, b_pu: Any, tap_re: Any, tap_im: Any, w_pu: Any) -> BranchParts:
    """MATPOWER's branch: a series RL element with half the charging b at each end and an
    ideal transformer t = ratio e^{j shift} = tap_re + j tap_im at the from end;
    y_tt = y_s + j w b/2, y_ff = y_s / |t|^2 + j w b / (2 |t|^2), y_ft = -y_s / conj(t),
    y_tf = -y_s / t."""
    g_s, b_s = series_admittance(r_pu, x_pu, w_pu)
    b_from, b_to = charging_at_ends(b_pu, tap_re, tap_im)
    _, b_from_w = shunt_admittance(0.0, b_from, w_pu)
    _, b_to_w = shunt_admittance(0.0, b_to, w_pu)
    tap2 = tap_re * tap_re + tap_im * tap_im
    c, s = tap_re / tap2, tap_im / tap2  # 1 / conj(t) = c + j s
    return BranchParts(
        ff=(g_s / tap2, b_s / tap2 + b_from_w),
        ft=(-(g_s * c - b_s * s), -(g_s * s + b_s * c)),
        tf=(-(g_s * c + b_s * s), -(b_s * c - g_s * s)),
        tt=(g_s, b_s + b_to_w),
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
