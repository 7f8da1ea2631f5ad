"""The fast paths of the phase network (issue 23, section 5) against the forms they replace: the
batched line Yprims against one line at a time, the two-terminal block against np.block, the
transformer's kept Yprim against a fresh one, the Jacobian's fixed pattern against a dense one
formed from the Wirtinger derivatives, the dense step against SuperLU's, a reused pattern and
column order against a fresh one, and a property name resolved once against the class's scan."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.dss import DssCircuit, read_dss
from mgflow.dss.classes import CLASSES
from mgflow.dss.model import DssObject, Where
from mgflow.errors import ConvergenceError
from mgflow.kinds import power_load
from mgflow.phase import LineMatrices, Transformer, Winding, WindingConnection, line_yprim, transformer_yprim
from mgflow.phase.lines import EarthReturn, line_yprims
from mgflow.phase.transforms import two_terminal_series
from mgflow.unbalanced import newton
from mgflow.unbalanced.build import build_network, round_off_floor_pu
from mgflow.unbalanced.from_dss import phase_circuit
from mgflow.unbalanced.newton import GROUND, LoadGroup, PhaseEquations

CASES = Path(__file__).resolve().parents[1] / "cases" / "opendss"
E_V = 230.0

_entry = st.floats(-2.0, 2.0, allow_nan=False)


def _matrix(values: list[float], n: int) -> np.ndarray:
    m = np.array(values[: n * n]).reshape(n, n)
    return np.asarray(m + m.T + 4.0 * n * np.eye(n))  # symmetric and dominant, as a line's R, X, C are


@settings(max_examples=30, deadline=None)
@given(
    st.integers(1, 4),
    st.lists(_entry, min_size=48, max_size=48),
    st.lists(st.floats(1e-4, 50.0), min_size=1, max_size=12),
    st.sampled_from([60.0, 50.0, 120.0, 300.0]),
    st.booleans(),
)
def test_batched_line_yprims_equal_one_line_at_a_time_to_the_bit(
    n: int, values: list[float], lengths_km: list[float], f_hz: float, default_earth: bool
) -> None:
    earth = EarthReturn() if default_earth else EarthReturn(0.0, 0.0)
    code = LineMatrices(_matrix(values, n), _matrix(values[16:], n), _matrix(values[32:], n), 1.0, 60.0, earth)
    batch = line_yprims(code, np.array(lengths_km), f_hz)
    assert batch.shape == (len(lengths_km), 2 * n, 2 * n)
    for k, length in enumerate(lengths_km):
        np.testing.assert_array_equal(batch[k], line_yprim(replace(code, length_km=length), f_hz))


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 4), st.lists(_entry, min_size=32, max_size=32), st.integers(1, 3))
def test_two_terminal_block_is_the_series_form_plus_its_shunts(n: int, values: list[float], stack: int) -> None:
    """[[Y + S, -Y], [-Y, Y + S]], as np.block writes it, for one element and for a stack."""
    y = np.array([_matrix(values, n) + 1j * _matrix(values[16:], n) * (k + 1) for k in range(stack)])
    shunt = 1j * np.eye(n) * 1e-4
    for k in range(stack):
        expected = np.block([[y[k] + shunt, -y[k]], [-y[k], y[k] + shunt]])
        np.testing.assert_array_equal(two_terminal_series(y, shunt)[k], expected)
        np.testing.assert_array_equal(two_terminal_series(y[k]), np.block([[y[k], -y[k]], [-y[k], y[k]]]))


def test_a_kept_transformer_yprim_is_a_fresh_one_and_the_callers_own() -> None:
    t = Transformer((Winding(WindingConnection.DELTA, 12.47, 500.0), Winding(kv=0.48, kva=500.0, rneut_ohm=0.0)))
    first = transformer_yprim(t, 60.0)
    first[0, 0] = 1e9  # a caller's edit stays the caller's
    again = transformer_yprim(t, 60.0)
    assert again[0, 0] != 1e9
    other = replace(t, windings=(t.windings[0], replace(t.windings[1], tap_pu=1.0125)))
    assert not np.array_equal(transformer_yprim(other, 60.0), again)  # a tap is part of the key
    # the same design spelled anew is found by value, and equals the first computation
    np.testing.assert_array_equal(transformer_yprim(replace(t), 60.0), again)
    # windings in a list (no key): formed afresh, the same matrix
    np.testing.assert_array_equal(transformer_yprim(replace(t, windings=list(t.windings)), 60.0), again)  # type: ignore[arg-type]


@pytest.mark.parametrize("cls", sorted(CLASSES))
def test_a_property_name_resolves_as_the_class_scan_resolves_it(cls: str) -> None:
    """Every prefix of every property name (and the name in other cases) means what
    DssClass.resolve and the synonyms make of it."""
    spec = CLASSES[cls]
    obj = DssObject(spec.name, "x", {}, Where(Path("x.dss"), 1))
    for prop in spec.props:
        for k in range(1, len(prop) + 1):
            for name in (prop[:k], prop[:k].upper(), prop[:k].lower()):
                canonical = spec.resolve(name) or name
                canonical = spec.synonyms.get(canonical, canonical)
                try:
                    got = obj.value(name)
                except KeyError:
                    assert canonical not in spec.defaults
                    continue
                assert got == spec.defaults[canonical]


def _two_loads(p_kw: float, q_kvar: float, alpha: float) -> PhaseEquations:
    group = LoadGroup(
        power_load.KIND,
        np.array([0, 0, 2]),
        np.array([GROUND, 1, GROUND]),
        np.array([E_V, E_V * np.sqrt(3), E_V]),
        np.array([p_kw, -q_kvar, p_kw]) * 1e3,
        np.array([q_kvar, p_kw, 0.0]) * 1e3,
        (np.array([alpha, 1.0, 2.0]), np.array([1.0, alpha, 0.0]), np.zeros(3), np.zeros(3)),
    )
    y = sp.csr_array(np.array([[3.0 - 2.0j, -1.0 + 0.5j, 0.0], [-1.0 + 0.5j, 1.5 - 1.0j, 0.0], [0.0, 0.0, 1.0 - 1.0j]]))
    return PhaseEquations(y, np.array([E_V * (3.0 - 2.0j), 0.0, E_V * (0.5 - 0.5j)]), np.full(3, E_V), 1e4, (group,))


@settings(max_examples=30, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(0.1, 3.0), st.floats(0.7, 1.3), st.floats(-3.0, 3.0))
def test_the_fixed_pattern_jacobian_is_the_block_form_of_its_wirtinger_derivatives(
    p_kw: float, q_kvar: float, alpha: float, v_pu: float, angle_rad: float
) -> None:
    """J = [[Re(A+B), -Im(A-B)], [Im(A+B), Re(A-B)]], A = Y + dI/dV, B = dI/dconj(V), the loads'
    derivatives stamped densely from load_currents; with node 2 held fixed it is the free block."""
    eq = _two_loads(p_kw, q_kvar, alpha)
    v = E_V * v_pu * np.exp(1j * (angle_rad + np.array([0.0, -2.1, 1.0])))
    _, di_dv, di_dvc = newton.load_currents(v, eq.loads[0])
    a, b = eq.y.toarray(), np.zeros((3, 3), dtype=complex)
    for unit, (f, t) in enumerate(zip(eq.loads[0].node_from, eq.loads[0].node_to, strict=True)):
        for r, c, sign in ((f, f, 1), (f, t, -1), (t, f, -1), (t, t, 1)):
            if r != GROUND and c != GROUND:
                a[r, c] += sign * di_dv[unit]
                b[r, c] += sign * di_dvc[unit]
    full = np.block([[(a + b).real, -(a - b).imag], [(a + b).imag, (a - b).real]])
    np.testing.assert_allclose(newton.jacobian(eq, v).toarray(), full, rtol=1e-14, atol=0.0)
    held = replace(eq, fixed=np.array([2]), v_fixed=np.array([v[2]]))
    free = np.array([0, 1, 3, 4])
    np.testing.assert_allclose(newton.jacobian(held, v).toarray(), full[np.ix_(free, free)], rtol=1e-14, atol=0.0)


@pytest.fixture(scope="module")
def ieee13() -> DssCircuit:
    return read_dss(CASES / "13Bus" / "IEEE13Nodeckt.dss")


# Two LUs of one Jacobian differ at round-off, and the feeders' Jacobians are ill-conditioned (condition
# 2e8 on the IEEE 13-node feeder, 9e12 on the 123-node one: the stiff substation): two Newtons that stop
# below the same tolerance then differ by ~3e-9 p.u. (measured on both), not by 1e-16.
_SAME_ROOT_PU = 1e-8


def test_the_dense_step_and_superlus_reach_the_same_feeder_solution(
    ieee13: DssCircuit, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The IEEE 13-node feeder (82 unknowns: dense) solved again with SuperLU: the same iterations
    and the same voltages to the round-off the feeder's conditioning leaves (SuperLU's Newton
    refactoring at every step, as the dense one does, not keeping factorizations)."""
    monkeypatch.setattr(newton, "CHORD_RATE", 0.0)
    net = build_network(phase_circuit(ieee13))
    tol = max(1e-10, round_off_floor_pu(net.equations, net.v_start))
    dense = newton.solve(net.equations, net.v_start, tol, 30)
    assert dense.pattern is not None and dense.pattern.dense_slot is not None
    monkeypatch.setattr(newton, "DENSE_MAX_UNKNOWNS", 0)
    sparse = newton.solve(net.equations, net.v_start, tol, 30)
    assert sparse.pattern is not None and sparse.pattern.dense_slot is None
    assert sparse.iterations == dense.iterations
    assert np.max(np.abs(sparse.v - dense.v) / net.v_base_v) < _SAME_ROOT_PU


def test_a_pattern_kept_from_a_solve_serves_equations_of_the_same_structure(monkeypatch: pytest.MonkeyPatch) -> None:
    """The IEEE 123-node feeder (sparse) at other load powers (the same nodes): the kept pattern and
    its SuperLU column order fit and give the fresh pattern's solution; another structure does not
    fit (a fresh pattern is built). Both Newtons refactor at every step: chord steps repeat each
    LU's round-off, and two column orders' chord iterates part by ~1e-8 p.u. on this conditioning."""
    monkeypatch.setattr(newton, "CHORD_RATE", 0.0)
    net = build_network(phase_circuit(read_dss(CASES / "123Bus" / "IEEE123Master.dss")))
    tol = max(1e-10, round_off_floor_pu(net.equations, net.v_start))
    big = replace(net.equations, loads=tuple(replace(g, p_w=1.3 * g.p_w) for g in net.equations.loads))
    first = newton.solve(net.equations, net.v_start, tol, 30)
    assert first.pattern is not None and first.pattern.fits(big)
    assert first.pattern.dense_slot is None and first.pattern.order.columns is not None
    fresh = newton.solve(big, net.v_start, tol, 30)
    kept = newton.solve(big, net.v_start, tol, 30, first.pattern)
    assert kept.pattern is first.pattern
    assert kept.iterations == fresh.iterations
    assert np.max(np.abs(kept.v - fresh.v) / net.v_base_v) < _SAME_ROOT_PU
    fewer = replace(net.equations, loads=net.equations.loads[1:])
    assert not first.pattern.fits(fewer)
    assert newton.solve(fewer, net.v_start, tol, 30, first.pattern).pattern is not first.pattern


@pytest.mark.parametrize("dense_max", [newton.DENSE_MAX_UNKNOWNS, 0])
def test_a_singular_jacobian_is_a_convergence_error_on_either_path(
    dense_max: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A node nothing reaches (its row of Y empty, no load on it): the step is NaN and the Newton
    reports not converged, as it did on spsolve's NaN, whichever LU is used."""
    monkeypatch.setattr(newton, "DENSE_MAX_UNKNOWNS", dense_max)
    y = sp.csr_array(np.array([[1.0 - 1.0j, 0.0], [0.0, 0.0]]))
    eq = PhaseEquations(y, np.array([E_V * (1.0 - 1.0j), 0.0]), np.full(2, E_V), 1e4, ())
    with pytest.raises(ConvergenceError):
        newton.solve(eq, np.array([0.0j, 1.0]), 1e-12, 5)
