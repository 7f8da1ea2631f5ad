"""The flux of a loop of lossless branches is a structural invariant, found from the topology
and removed like Kirchhoff's law at inductive nodes; ``modes`` and ``pss`` share one margin
for "marginal" (``mgflow.dynamics.stability``)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.cli import main
from mgflow.dynamics.builder import build_model, lossless_loops
from mgflow.dynamics.modes import Modes, operating_point_modes, state_matrix
from mgflow.dynamics.simulate import initial_point
from mgflow.dynamics.stability import MARGINAL_RATE_PER_S, verdict
from mgflow.report.text import modes_summary, pss_summary


def _cyclomatic(n_node: int, edges: list[tuple[int, int]]) -> int:
    """m - n + c of the graph the edges span (union-find, counted on the nodes they touch)."""
    parent = list(range(n_node))

    def root(a: int) -> int:
        while parent[a] != a:
            a = parent[a]
        return a

    merged = 0
    for a, b in edges:
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[ra] = rb
            merged += 1
    return len(edges) - merged  # m - (n_touched - c) = m - merges


edge_lists = st.integers(2, 6).flatmap(
    lambda n: st.tuples(
        st.just(n),
        st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).filter(lambda e: e[0] != e[1]), max_size=9),
    )
)


@settings(max_examples=60, deadline=None)
@given(edge_lists)
def test_with_unit_taps_the_loops_are_the_cycle_space(graph: tuple[int, list[tuple[int, int]]]) -> None:
    n, edges = graph
    f = np.array([a for a, _ in edges], dtype=np.int64)
    t = np.array([b for _, b in edges], dtype=np.int64)
    loops = lossless_loops(f, t, np.ones(len(edges), dtype=complex), n)
    assert len(loops) == _cyclomatic(n, edges)


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 6), st.lists(st.floats(0.9, 1.1), min_size=6, max_size=6), st.booleans())
def test_a_ring_of_transformers_is_a_loop_only_if_its_taps_multiply_to_one(
    n: int, ratios: list[float], balanced: bool
) -> None:
    taps = np.array(ratios[:n], dtype=complex)
    if balanced:
        taps[-1] = 1.0 / np.prod(taps[:-1])
    elif abs(np.prod(taps) - 1.0) < 1e-3:
        taps[-1] *= 1.01
    ring = np.arange(n)
    loops = lossless_loops(ring, (ring + 1) % n, taps, n)
    assert len(loops) == (1 if balanced else 0)


def _triangle(r_ohm: float) -> mgflow.Case:
    """lab_3dg with its lines closed into a triangle PCC1-PCC2-PCC3 of resistance r_ohm."""
    data: dict[str, Any] = yaml.safe_load((CASES / "lab_3dg.yaml").read_text())
    data["lines"] = [
        {"id": "L12", "from": "PCC1", "to": "PCC2", "r_ohm": r_ohm, "l_mh": 1.45},
        {"id": "L23", "from": "PCC2", "to": "PCC3", "r_ohm": r_ohm, "l_mh": 1.45},
        {"id": "L13", "from": "PCC1", "to": "PCC3", "r_ohm": r_ohm, "l_mh": 2.9},
    ]
    return mgflow.Case.from_dict(data)


def test_a_lossless_triangle_removes_its_flux_mode_and_keeps_every_other() -> None:
    lossless = build_model(_triangle(0.0))
    loops = [inv for inv in lossless.invariants if inv.label.startswith("loop flux")]
    assert len(loops) == 2  # one loop, its flux's d and q parts
    # The rows span a subspace A maps into itself: C A = M C (M turns at the frame's speed).
    x, z = initial_point(lossless, "pf")
    a = state_matrix(lossless, x, z, lossless.p_nominal)
    c = lossless.invariant_matrix()[[lossless.invariants.index(inv) for inv in loops]]
    m, *_ = np.linalg.lstsq(c.T, (c @ a).T, rcond=None)
    assert np.max(np.abs(m.T @ c - c @ a)) <= 1e-9 * np.max(np.abs(a))
    nu_hz = mgflow.solve(_triangle(0.0)).frequency_hz
    assert np.sort(np.linalg.eigvals(m).imag) == pytest.approx([-2 * math.pi * nu_hz, 2 * math.pi * nu_hz])
    # The independent truth: the same triangle with 1e-7 ohm has that mode just left of the
    # axis at j omega and every other mode where the lossless one has it.
    removed = operating_point_modes(lossless).eigenvalues
    lossy = operating_point_modes(build_model(_triangle(1e-7))).eigenvalues
    flux = np.flatnonzero((np.abs(np.abs(lossy.imag) - 2 * math.pi * nu_hz) < 1e-3) & (lossy.real > -1e-3))
    assert len(flux) == 2 and np.all(lossy[flux].real < 0.0)
    rest = np.delete(lossy, flux)
    assert len(rest) == len(removed)
    for lam in removed:
        assert np.min(np.abs(rest - lam)) <= 1e-4 * max(1.0, abs(lam))


def _case14_with(tmp_path: Any, name: str, rows: dict[str, str]) -> mgflow.Case:
    """case14 with some branch rows replaced (each must be found)."""
    text = (CASES / "case14.m").read_text()
    for old, new in rows.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return mgflow.load_case(path)


EQUAL_TAPS = {"\t4\t9\t0\t0.55618\t0\t0\t0\t0\t0.969": "\t4\t9\t0\t0.55618\t0\t0\t0\t0\t0.978"}
LOSSY_LOOP = {f"\t{f}\t{t}\t0\t": f"\t{f}\t{t}\t1e-9\t" for f, t in ((4, 7), (4, 9), (7, 9))}


def test_case14s_transformer_loop_is_no_invariant_while_its_taps_differ(tmp_path) -> None:
    """case14's loop 4-7-9 has taps 0.978 and 0.969: its voltages do not cancel, the loop's
    dc current runs through 7-8 into the condenser at bus 8, and the mode at j omega (+7.6e-5
    1/s) is the model's, not structural. With equal taps it is exactly the loop's flux."""
    shipped = mgflow.load_case(CASES / "case14.m")
    assert not [inv for inv in build_model(shipped).invariants if inv.label.startswith("loop flux")]
    # Its mode is robust: 1e-9 p.u. on the three transformers moves it by about -1e-6 1/s.
    growing = operating_point_modes(build_model(shipped)).max_real_part
    damped = operating_point_modes(build_model(_case14_with(tmp_path, "r.m", LOSSY_LOOP))).max_real_part
    assert growing > 5e-5 and -3e-6 < damped - growing < 0.0
    model = build_model(_case14_with(tmp_path, "equal.m", EQUAL_TAPS))
    assert len([inv for inv in model.invariants if inv.label.startswith("loop flux")]) == 2
    modes = operating_point_modes(model)
    # The truth: the same case with 1e-9 p.u. on the loop's three transformers.
    lossy_case = _case14_with(tmp_path, "lossy.m", {**EQUAL_TAPS, **LOSSY_LOOP})
    lossy = operating_point_modes(build_model(lossy_case)).eigenvalues
    assert -1e-5 < lossy[0].real < 0.0 and abs(abs(lossy[0].imag) - 100 * math.pi) < 1e-3
    assert modes.max_real_part == pytest.approx(lossy[2].real, rel=1e-6)  # the next pair
    assert modes.status == "stable"


def _modes_with_rightmost(rate_per_s: float) -> Modes:
    values = np.array([rate_per_s + 314.0j, rate_per_s - 314.0j, -5.0 + 0j])
    vectors = np.eye(3, dtype=complex)
    return Modes(values, lambda k: (vectors[:, k], vectors[k]), ["a", "b", "c"], 0)


@pytest.mark.parametrize("scale", [-0.99, 0.5, 0.99])
def test_a_mode_at_the_margin_is_marginal_in_modes_and_in_pss(scale: float, switched_lab) -> None:
    assert verdict(MARGINAL_RATE_PER_S) == verdict(-MARGINAL_RATE_PER_S) == "marginal"  # both ends in
    rate = scale * MARGINAL_RATE_PER_S
    modes = _modes_with_rightmost(rate)
    assert modes.status == "marginal" and not modes.stable()
    assert modes_summary(modes, "m", "m.yaml", 3).splitlines()[2].startswith("marginal:")
    result = dataclasses.replace(switched_lab, multipliers=np.array([math.exp(rate * switched_lab.period_s)]))
    assert result.status == "marginal" and result.stable is False
    assert "marginal: max |mu|" in pss_summary(result, "lab.yaml")
    # Just outside the band, each says so, and both agree.
    for outside, expected in ((3.0, "unstable"), (-3.0, "stable")):
        mu = np.array([math.exp(outside * MARGINAL_RATE_PER_S * switched_lab.period_s)])
        assert dataclasses.replace(switched_lab, multipliers=mu).status == expected
        assert _modes_with_rightmost(outside * MARGINAL_RATE_PER_S).status == expected == verdict(outside * 1e-6)


@pytest.fixture(scope="module")
def switched_lab():
    """The lossless triangle's periodic steady state (averaged units: a small map)."""
    from mgflow.periodic.run import pss

    return pss(_triangle(0.0))


def test_pss_removes_the_loops_multiplier_and_agrees_with_modes(switched_lab) -> None:
    mu = np.asarray(switched_lab.multipliers)
    # exp(lambda T) of the averaged model's rightmost mode; no multiplier left at 1
    rightmost = operating_point_modes(build_model(_triangle(0.0))).max_real_part
    assert np.max(np.abs(mu)) == pytest.approx(math.exp(rightmost * switched_lab.period_s), abs=1e-6)
    assert switched_lab.status == "stable"


def test_the_modes_command_exits_0_on_a_marginal_case(tmp_path, monkeypatch) -> None:
    import mgflow.dynamics.modes as modes_module

    monkeypatch.setattr(modes_module, "operating_point_modes", lambda model: _modes_with_rightmost(5e-7))
    result = CliRunner().invoke(main, ["modes", str(CASES / "lab_3dg.yaml")])
    assert result.exit_code == 0 and "marginal" in result.output
    monkeypatch.setattr(modes_module, "operating_point_modes", lambda model: _modes_with_rightmost(5e-6))
    assert CliRunner().invoke(main, ["modes", str(CASES / "lab_3dg.yaml")]).exit_code == 5


def test_the_eopf_stability_check_judges_by_the_same_margin(monkeypatch) -> None:
    import mgflow.opf.stability as opf_stability

    case = mgflow.load_case(CASES / "lab_3dg.yaml")
    check = opf_stability.StabilityCheck(case)
    for rate, expected in ((0.5e-6, "marginal"), (-0.5e-6, "marginal"), (-3e-6, "stable"), (3e-6, "unstable")):
        monkeypatch.setattr(opf_stability, "rightmost_real_part", lambda *args, rate=rate: rate)
        judged = check.at(case, [])
        assert judged is not None and judged["status"] == expected == verdict(rate)
        assert judged["stable"] is (expected == "stable")
