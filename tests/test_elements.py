"""The element laws against complex arithmetic written independently, and the same law
evaluated by numpy and by CasADi."""

from __future__ import annotations

import casadi as ca
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow import elements
from mgflow.kinds import line_models

positive = st.floats(1e-6, 1e3, allow_nan=False)
real = st.floats(-1e3, 1e3, allow_nan=False)


@given(positive, real, st.floats(0.0, 50.0))
@settings(max_examples=300)
def test_series_admittance_is_one_over_r_plus_j_w_x(r, x, w):
    g, b = elements.series_admittance(r, x, w)
    assert abs(complex(g, b) - 1.0 / complex(r, w * x)) <= 1e-12 * abs(1.0 / complex(r, w * x))


def test_series_admittance_does_not_overflow():
    g, b = elements.series_admittance(1e300, 0.0, 1.0)
    assert g == 1e-300 and b == 0.0


@given(positive, real, st.floats(-1.0, 1.0), st.floats(0.5, 1.5), st.floats(-0.5, 0.5), st.floats(0.1, 3.0))
@settings(max_examples=200)
def test_branch_two_port_is_the_pi_model_with_an_ideal_transformer(r, x, b, ratio, shift, w):
    # Written from the circuit: an ideal transformer t:1 at the from end, then the pi
    # section; the currents into both ends for two independent voltage vectors.
    t = ratio * np.exp(1j * shift)
    ys, yc = 1.0 / complex(r, w * x), 0.5j * w * b
    parts = _lumped_two_port(r, x, b, t.real, t.imag, w)
    y = {k: complex(*getattr(parts, k)) for k in ("ff", "ft", "tf", "tt")}
    for vf, vt in ((1.0 + 0.2j, 0.9 - 0.1j), (0.3j, 1.1)):
        v_inner = vf / t  # the from voltage seen through the transformer
        i_series = (v_inner - vt) * ys
        i_to = -i_series + yc * vt
        i_inner = i_series + yc * v_inner
        i_from = i_inner / np.conj(t)  # power conserved across the ideal transformer
        assert abs(y["ff"] * vf + y["ft"] * vt - i_from) < 1e-9 * (1 + abs(i_from))
        assert abs(y["tf"] * vf + y["tt"] * vt - i_to) < 1e-9 * (1 + abs(i_to))


@given(real, real, real, real)
@settings(max_examples=200)
def test_power_current_carries_its_power(v_re, v_im, p, q):
    if abs(complex(v_re, v_im)) < 1e-3:
        return
    i = complex(*elements.power_current(v_re, v_im, p, q))
    s = complex(v_re, v_im) * np.conj(i)
    assert abs(s - complex(p, q)) <= 1e-9 * (1 + abs(complex(p, q)))


@given(real, real, real, real)
@settings(max_examples=200)
def test_power_admittance_draws_its_power(v_re, v_im, p, q):
    """v conj(y v) = P + jQ: the admittance a power load is carried as in the time domain."""
    v = complex(v_re, v_im)
    if abs(v) < 1e-3:
        return
    y = complex(*elements.power_admittance(abs(v) ** 2, p, q))
    assert abs(v * np.conj(y * v) - complex(p, q)) <= 1e-9 * (1 + abs(complex(p, q)))


def _lumped_two_port(r, x, b, tap_re, tap_im, w):
    return line_models.MODELS[line_models.PI].two_port(line_models.LineData(r, x, b, tap_re, tap_im), w)


def test_numpy_and_casadi_evaluate_one_law_alike():
    w = ca.SX.sym("w")
    r, x, b, ratio, shift = 0.02, 0.08, 0.01, 0.97, 0.1
    t = ratio * np.exp(1j * shift)
    symbolic = ca.Function("f", [w], [ca.vertcat(*[v for pair in _lumped_two_port(
        r, x, b, t.real, t.imag, w) for v in pair])])  # fmt: skip
    for speed in (0.0, 0.98, 1.0, 13.0):
        numeric = [v for pair in _lumped_two_port(r, x, b, t.real, t.imag, speed) for v in pair]
        assert np.allclose(np.array(symbolic(speed)).ravel(), numeric, rtol=1e-14, atol=1e-14)
