"""A resonance's Q does not depend on the grid it was found on: a sharp tank on a coarse
grid, whose nearest grid value lies below the half-power level, against the closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import rl_shunt_case
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.scan.resonance import CROSSING_RTOL
from mgflow.scan.run import scan

L_MH, Q_KVAR, V_KV, F_HZ = 2.0, 40.0, 0.4, 50.0


def _tank(r_ohm: float) -> mgflow.Case:
    """(R + j w L) || C: the RL line into the capacitor."""
    return rl_shunt_case(r_ohm, L_MH, Q_KVAR, V_KV, F_HZ)


def tank_quality(r: float) -> float:
    """f0 / (f2 - f1) of |Z|^2 = (R^2 + w^2 L^2) / ((1 - w^2 L C)^2 + w^2 R^2 C^2): the peak
    where d|Z|^2/dw^2 = 0, w0^2 = sqrt(1 + 2 R^2 C / L) / (L C) - R^2 / L^2, and the half-power
    frequencies the two roots s = w^2 of 2 (R^2 + s L^2) = Zp^2 ((1 - s L C)^2 + s R^2 C^2)."""
    ind = L_MH * 1e-3
    c = Q_KVAR * 1e3 / ((V_KV * 1e3) ** 2 * 2 * math.pi * F_HZ)
    w0 = math.sqrt(math.sqrt(1 + 2 * r * r * c / ind) / (ind * c) - r * r / (ind * ind))
    zp2 = (r * r + w0 * w0 * ind * ind) / ((1 - w0 * w0 * ind * c) ** 2 + (w0 * r * c) ** 2)
    s1, s2 = np.roots([zp2 * (ind * c) ** 2, zp2 * ((r * c) ** 2 - 2 * ind * c) - 2 * ind * ind, zp2 - 2 * r * r])
    return w0 / abs(math.sqrt(s1.real) - math.sqrt(s2.real))


def test_the_coarse_grid_of_the_issue_gives_the_fine_grids_q() -> None:
    """R = 0.02 ohm (Q about 80): at 50 points the grid's largest value lies below the
    half-power level (the search from it found no crossing: Q was NaN)."""
    f_min, f_max, points = 50.0, 5000.0, 50
    result = scan(_tank(0.02), buses=("B1",), f_min_hz=f_min, f_max_hz=f_max, points=points)
    (peak,) = [r for r in result.resonances if r.kind == "parallel"]
    assert np.max(np.abs(result.z_ohm[:, 0])) < peak.z_ohm / math.sqrt(2)  # the coarse case
    assert peak.quality == pytest.approx(tank_quality(0.02), rel=1e-8)


@settings(max_examples=25, deadline=None)
@given(points=st.integers(8, 400), r_ohm=st.sampled_from([0.005, 0.02, 0.1, 0.5]))
def test_q_is_the_closed_form_whatever_the_grid(points: int, r_ohm: float) -> None:
    result = scan(_tank(r_ohm), buses=("B1",), f_min_hz=50.0, f_max_hz=5000.0, points=points)
    (peak,) = [r for r in result.resonances if r.kind == "parallel"]
    # each half-power frequency is found to CROSSING_RTOL of itself, so Q = f0 / width to
    # about 2 CROSSING_RTOL Q of itself (1e-9 at Q 10, 6e-8 at the 317 of r = 0.005)
    q = tank_quality(r_ohm)
    assert peak.quality == pytest.approx(q, rel=max(1e-9, 2 * CROSSING_RTOL * q))
