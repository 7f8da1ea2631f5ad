"""The resonances refined all at once (``scan.roots``, lockstep ITP): each root within its
tolerance in at most bisection's steps plus one, the tank's peak where the closed form puts
it, every resonance of a 12-bus network the extremum of a dense brute-force grid around it,
and the scan's result in the result contract."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from conftest import CASES, rl_shunt_case
from hypothesis import given, settings
from hypothesis import strategies as st
from test_results import _check_contract

import mgflow
from mgflow.scan.network import scan_network
from mgflow.scan.resonance import CROSSING_RTOL, MODEL_STEPS, REFINE_RTOL
from mgflow.scan.roots import SLACK_STEPS, roots
from mgflow.scan.run import impedances, scan

L_MH, Q_KVAR, V_KV, F_HZ = 2.0, 40.0, 0.4, 50.0
POINTS_A_RESONANCE = 9  # Z and dZ/df at once a point: the slope's zero (|Z| there) and the two crossings


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(0.01, 100.0), min_size=1, max_size=20),
    st.sampled_from([1, 3, 9, 25]),  # x^p - c: p 25 is the one-sided case regula falsi stalls on
    st.sampled_from([1e-4, 1e-9, 1e-13]),
)
def test_every_root_is_within_its_half_width_in_bisections_steps(cs: list[float], power: int, tol: float) -> None:
    c = np.array(cs)
    truth = c ** (1.0 / power)
    low, high = 0.5 * truth, 3.0 * truth  # brackets of unequal sides: the root nowhere in the middle
    calls = np.zeros(len(c), dtype=int)

    def function(x: np.ndarray, idx: np.ndarray) -> np.ndarray:
        calls[idx] += 1
        return np.asarray((x / truth[idx]) ** power - 1.0)  # scaled: the root exactly at truth

    half_width = tol * truth
    found = roots(function, low, high, function(low, np.arange(len(c))), function(high, np.arange(len(c))), half_width)
    calls -= 1  # the two ends' evaluation above counted once
    assert np.all(np.abs(found - truth) <= half_width * (1.0 + 1e-12))
    bisections = np.ceil(np.log2((high - low) / (2.0 * half_width)))
    assert np.all(calls <= bisections + SLACK_STEPS)


def test_a_function_without_values_stops_at_bisections_count() -> None:
    """nan takes neither side of the bracket: the steps stop at the worst case, not never."""
    calls: list[int] = []

    def nothing(x: np.ndarray, idx: np.ndarray) -> np.ndarray:
        calls.append(len(idx))
        return np.full(len(x), np.nan)

    found = roots(nothing, np.array([0.0]), np.array([1.0]), np.array([-1.0]), np.array([1.0]), np.array([1e-6]))
    assert len(calls) == math.ceil(math.log2(1.0 / 2e-6)) + SLACK_STEPS and 0.0 <= found[0] <= 1.0


def _tank_peak(r: float) -> tuple[float, float]:
    """(R + j w L) || C: the peak of |Z| where d|Z|^2/dw^2 = 0, w0^2 = sqrt(1 + 2 R^2 C / L)
    / (L C) - R^2 / L^2, and |Z| there."""
    ind = L_MH * 1e-3
    c = Q_KVAR * 1e3 / ((V_KV * 1e3) ** 2 * 2 * math.pi * F_HZ)
    w0 = math.sqrt(math.sqrt(1 + 2 * r * r * c / ind) / (ind * c) - r * r / (ind * ind))
    z = complex(r, w0 * ind) / (1 - w0 * w0 * ind * c + 1j * w0 * r * c)
    return w0 / (2 * math.pi), abs(z)


@settings(max_examples=12, deadline=None)
@given(points=st.integers(8, 3000), r_ohm=st.sampled_from([0.005, 0.02, 0.1, 0.5, 2.0]))
def test_the_tanks_peak_is_the_closed_form_whatever_the_grid(points: int, r_ohm: float) -> None:
    result = scan(rl_shunt_case(r_ohm, L_MH, Q_KVAR, V_KV, F_HZ), buses=("B1",), f_min_hz=50.0, points=points)
    (peak,) = [r for r in result.resonances if r.kind == "parallel"]
    f0, z0 = _tank_peak(r_ohm)
    # to REFINE_RTOL, broad peaks too: the exact slope's zero is resolved to its round-off
    # over its curvature, about eps / Q^2 (Q ~ w0 L / R), far below it
    assert peak.f_hz == pytest.approx(f0, rel=REFINE_RTOL)
    assert peak.z_ohm == pytest.approx(z0, rel=1e-12)


def test_every_resonance_of_the_12_bus_network_is_the_extremum_of_a_dense_grid_around_it() -> None:
    """A second route: |Z| on 401 points across +-4e-7 of each refined f0 from the
    frequencies-at-once solve (not the refinement's one-point-a-node one). The refined
    extremum lies within two of those points of the grid's, and no grid value beats it by
    more than round-off."""
    case = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    result = scan(case)
    sn = scan_network(case)
    f_nom = sn.net.omega_nom_rad_s / (2 * math.pi)
    offsets = np.linspace(-4e-7, 4e-7, 401)
    assert len(result.resonances) > 40
    for r in result.resonances:
        node = np.array([sn.net.node_ids.index(r.bus)])
        z = np.abs(impedances(sn, r.f_hz * (1 + offsets) / f_nom, node)[:, 0])
        sign = 1.0 if r.kind == "series" else -1.0
        best = int(np.argmin(sign * z))
        if 0 < best < len(z) - 1:  # an extremum flatter than the span has no brute-force place
            assert abs(offsets[best]) <= 2 * (offsets[1] - offsets[0]) + 1e-10, r
        assert sign * (z[best] - r.z_ohm) >= -1e-13 * r.z_ohm, r


def test_the_scan_result_keeps_the_result_contract() -> None:
    result = scan(mgflow.load_case(CASES / "resonance_3dg.yaml"), buses=("N1",), points=300)
    _check_contract(result, {"resonances"})
    assert result.status in {"clear", "resonance_near_switching"}
    assert set(result.timings_s) == {"network", "grid", "resonances", "rest"}
    assert result.to_dict()["timings_s"] == dict(result.timings_s)
    assert result.tables()["resonances"].ids == [f"{r.bus}@{r.f_hz:.6g}" for r in result.resonances]


def test_the_refinement_asks_for_all_resonances_in_one_solve_a_step(monkeypatch: pytest.MonkeyPatch) -> None:
    """Work, not time: the calls to the solver do not grow with the resonances. Before,
    each point of each resonance was its own call (1676 for these 61 resonances); now the
    grid, each model step of the slopes' zeros (Z and its exact dZ/df from one solve a
    point, at most MODEL_STEPS) and of the half-power crossings; and where a model does not
    settle, ITP's steps (at most bisection's count from a grid step to the tolerance, plus
    one) and |Z| at its f0. The points a resonance asks for: about 37 factorizations each
    with ITP on central differences of |Z| (two solves a slope), about 7 now."""
    import mgflow.scan.run as run

    calls: list[int] = []

    def counted(function: Callable[..., Any]) -> Callable[..., Any]:
        def call(sn: Any, nu: np.ndarray, *args: Any, **kwargs: Any) -> Any:
            calls.append(len(nu))
            return function(sn, nu, *args, **kwargs)

        return call

    monkeypatch.setattr(run, "solved", counted(run.solved))
    monkeypatch.setattr(run, "driving_points", counted(run.driving_points))
    result = run.scan(mgflow.load_case(CASES / "hierarchical_12bus.yaml"))
    step = math.log(10_000.0 / 10.0) / 1999  # the default grid's, in log f
    bound = 4 + 2 * MODEL_STEPS + (math.ceil(math.log2(2 * step / REFINE_RTOL)) + SLACK_STEPS)
    bound += math.ceil(math.log2(2 * step / CROSSING_RTOL)) + SLACK_STEPS
    assert len(result.resonances) > 40
    assert len(calls) <= bound  # whatever the count of resonances (the old route: 1676)
    assert (sum(calls) - 2000) / len(result.resonances) <= POINTS_A_RESONANCE
