"""The regulators' loop with the Newton keeping factorizations (chord steps, issue 23 section 5):
the same taps and voltages as the Newton that factorizes at every step, with fewer
factorizations; every solution meets its tolerance on the true residual; a tap change restamps
Y in place, equal to a fresh build, its structure kept so that the Jacobian's pattern fits."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.dss import read_dss
from mgflow.unbalanced import newton
from mgflow.unbalanced.build import PhaseNetwork, build_network, round_off_floor_pu, with_taps
from mgflow.unbalanced.circuit import PhaseCircuit
from mgflow.unbalanced.from_dss import phase_circuit
from mgflow.unbalanced.newton import GROUND, PhaseEquations
from mgflow.unbalanced.regcontrol import RegulatedSolution, solve_regulated

CASES = Path(__file__).resolve().parents[1] / "cases" / "opendss"
# Two Newtons stopping below the same tolerance on these ill-conditioned Jacobians differ by some
# 1e-8 p.u. (IEEE 37's all-delta feeder 1.2e-8, measured), far inside the 1e-6 p.u. against OpenDSS.
SAME_ROOT_PU = 5e-8
FEEDERS = ("123Bus/IEEE123Master.dss", "34Bus/ieee34Mod1.dss", "37Bus/ieee37.dss", "13Bus/IEEE13Nodeckt.dss")


@cache
def _circuit(entry: str) -> PhaseCircuit:
    return phase_circuit(read_dss(CASES / entry))


def _run(entry: str, monkeypatch: pytest.MonkeyPatch, chord_rate: float) -> tuple[RegulatedSolution, int]:
    """The loop with ``chord_rate`` and the number of Jacobian factorizations it made."""
    made = [0]
    factor = newton._factor

    def counting(pattern: newton.JacobianPattern, values: np.ndarray) -> newton.Solver:
        made[0] += 1
        return factor(pattern, values)

    with monkeypatch.context() as m:
        m.setattr(newton, "CHORD_RATE", chord_rate)
        m.setattr(newton, "_factor", counting)
        return solve_regulated(_circuit(entry)), made[0]


@pytest.mark.parametrize("entry", FEEDERS)
def test_the_kept_factorizations_reach_the_full_newtons_taps_and_voltages(
    entry: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every node within SAME_ROOT_PU of the full Newton's."""
    full, full_made = _run(entry, monkeypatch, 0.0)
    kept, kept_made = _run(entry, monkeypatch, newton.CHORD_RATE)
    assert dict(kept.taps) == dict(full.taps)
    assert kept.control_iterations == full.control_iterations
    base = full.solution.network.v_base_v
    assert np.max(np.abs(kept.solution.solution.v - full.solution.solution.v) / base) < SAME_ROOT_PU
    pattern = kept.solution.solution.pattern
    assert pattern is not None
    if pattern.chords:  # sparse: fewer factorizations than the full Newton's one per iteration
        assert kept_made < full_made
    else:  # dense: a factorization per iteration either way
        assert kept_made == full_made


def _free_mismatch_pu(eq: PhaseEquations, v: np.ndarray) -> float:
    """The current mismatch of the free nodes (p.u. of each node's base current), the loads'
    currents summed into their nodes one unit at a time: the residual written a second way."""
    current = eq.y @ v - eq.i_source_a
    for group in eq.loads:
        into = newton.load_currents(v, group)[0]
        for k, (f, t) in enumerate(zip(group.node_from.tolist(), group.node_to.tolist(), strict=True)):
            current[f] += into[k]
            if t != GROUND:
                current[t] -= into[k]
    free = np.setdiff1d(np.arange(v.size), eq.fixed)
    return float(np.max(np.abs(current[free]) * eq.v_base_v[free]) / eq.s_base_va)


@pytest.mark.parametrize("entry", FEEDERS)
def test_the_solution_meets_its_tolerance_on_the_true_residual(entry: str) -> None:
    """The stopping test is the true residual's, whatever steps led there (chord or Newton)."""
    solved = solve_regulated(_circuit(entry)).solution
    network = solved.network
    tol = max(1e-10, round_off_floor_pu(network.equations, network.v_start))
    assert _free_mismatch_pu(network.equations, solved.solution.v) <= tol
    assert solved.solution.factorizations <= solved.solution.iterations


@cache
def _network(entry: str) -> PhaseNetwork:
    return build_network(_circuit(entry))


@settings(max_examples=20, deadline=None)
@given(st.sampled_from(FEEDERS), st.lists(st.integers(-16, 16), min_size=3, max_size=3))
def test_a_tap_change_restamps_y_as_a_fresh_build_and_keeps_its_structure(entry: str, steps: list[int]) -> None:
    network = _network(entry)
    circuit = network.circuit
    taps = {
        r.transformer: tuple(w.tap_pu + step * r.step_pu for w in circuit.transformer(r.transformer)[1].windings)
        for r, step in zip(circuit.regulators, steps, strict=False)
    }
    restamped = with_taps(network, taps, network.v_start).equations.y
    fresh = build_network(circuit.with_taps(taps)).equations.y
    y = network.equations.y
    assert np.array_equal(restamped.indptr, y.indptr) and np.array_equal(restamped.indices, y.indices)
    scale = np.max(np.abs(y.data))
    np.testing.assert_allclose(restamped.toarray(), fresh.toarray(), rtol=0.0, atol=1e-14 * scale)
