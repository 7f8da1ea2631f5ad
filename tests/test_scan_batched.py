"""The refinement's batched factorization (``scan.elimination``: L D L^T of many symmetric
matrices at once, without pivoting, in a nested-dissection order) against numpy's dense
pivoted solve, its fall-back to SuperLU where a pivot vanishes, and the closed-loop scan's
exact dZ/df (``ClosedLoop.slopes_pu``, the chain rule through the modes and the frame)
against a Richardson-extrapolated central difference of Z, and the resonances it refines
against the sign change of that difference's slope of |Z| around each."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
import mgflow.scan.network as scan_network_module
from mgflow.scan import elimination as elimination_module
from mgflow.scan.closed_loop import closed_loop
from mgflow.scan.elimination import dissection_order, elimination
from mgflow.scan.network import scan_network
from mgflow.scan.run import scan

STEP = 1e-4  # relative: the central difference's, Richardson-extrapolated from it and twice it
SIDE = 1e-10  # relative: where the slope of |Z| is taken on either side of a refined f0


def _symmetric_pattern(n: int, density: float, seed: int) -> sp.csr_matrix:
    rng = np.random.default_rng(seed)
    upper = sp.random(n, n, density=density, random_state=rng, format="coo")
    ring = sp.eye(n, k=1) if n > 1 else sp.csr_matrix((n, n))
    pattern = (upper + upper.T + ring + ring.T + sp.eye(n)).tocsr()
    pattern.data[:] = 1.0
    return pattern


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 90), st.floats(0.0, 0.15), st.integers(0, 2**31 - 1), st.integers(1, 6))
def test_the_batched_elimination_solves_as_a_dense_pivoted_solve(n: int, density: float, seed: int, batch: int) -> None:
    """Random complex symmetric matrices on a random pattern (an admittance matrix's kind:
    a conductance part making it definite, susceptances of either sign), each its own
    values, one right-hand side each: x against numpy's LU with partial pivoting."""
    graph = _symmetric_pattern(n, density, seed)
    order = dissection_order(graph)
    assert sorted(order.tolist()) == list(range(n))  # a permutation
    place = np.empty(n, dtype=np.int64)
    place[order] = np.arange(n)
    permuted = sp.csc_matrix(graph[order][:, order])
    permuted.sort_indices()
    plan = elimination(permuted.indptr, permuted.indices, n)
    rng = np.random.default_rng(seed + 1)
    cols, rows = np.repeat(np.arange(n), np.diff(permuted.indptr)), permuted.indices  # CSC: by column
    matrices = []
    for _ in range(batch):
        values = sp.coo_matrix(
            (rng.uniform(0.1, 1.0, len(rows)) + 1j * rng.uniform(-3.0, 3.0, len(rows)), (rows, cols)), shape=(n, n)
        ).toarray()
        values = np.triu(values) + np.triu(values, 1).T  # symmetric
        values += np.diag(np.sum(np.abs(values.real), axis=1))  # the conductances' diagonal
        matrices.append(values)
    data = np.array([m[rows, cols] for m in matrices])
    rhs = rng.normal(size=(n, batch)) + 1j * rng.normal(size=(n, batch))
    factors = plan.factor(data[:, plan.lower].T)
    assert np.all(factors.stable)
    solved = plan.solve(factors, rhs)
    truth = np.array([np.linalg.solve(m, rhs[:, k]) for k, m in enumerate(matrices)]).T
    np.testing.assert_allclose(solved, truth, rtol=1e-10, atol=1e-12 * np.max(np.abs(truth)))


def test_a_vanishing_pivot_is_reported_and_the_refinement_pivots_instead(monkeypatch: pytest.MonkeyPatch) -> None:
    """[[0, 1], [1, 0]] has no L D L^T: its factors are marked unstable. In the scan's
    driving points, every point marked so (GROWTH_MAX below every multiplier) takes
    SuperLU's pivoted route and gives the batched route's Z and dZ/dnu; and a batch of
    one point gives the batch's figures to the bit (each point's arithmetic its own)."""
    swap = np.array([[0.0, 1.0], [1.0, 0.0]], dtype=complex)
    pattern = sp.csc_matrix(np.ones((2, 2)))
    plan = elimination(pattern.indptr, pattern.indices, 2)
    assert not plan.factor(sp.csc_matrix(swap + 1e-300 * np.ones((2, 2))).data[plan.lower, None]).stable[0]

    monkeypatch.setattr(scan_network_module, "DENSE_MAX", 0)  # the sparse route
    sn = scan_network(mgflow.load_case(CASES / "hierarchical_12bus.yaml"))
    nu = np.geomspace(0.3, 150.0, 40)
    at = np.arange(40) % len(sn.open_nodes)
    batched = scan_network_module.driving_points(sn, nu, at)
    with monkeypatch.context() as one_by_one:
        one_by_one.setattr(scan_network_module, "ELIMINATION_ENTRIES", 1)  # a point a batch: the same figures
        for mine, alone in zip(batched, scan_network_module.driving_points(sn, nu, at), strict=True):
            np.testing.assert_array_equal(mine, alone)
    monkeypatch.setattr(elimination_module, "GROWTH_MAX", -1.0)
    pivoted = scan_network_module.driving_points(sn, nu, at)
    for mine, theirs in zip(batched, pivoted, strict=True):
        np.testing.assert_allclose(mine, theirs, rtol=1e-11)


def _richardson(function, f_hz: np.ndarray, step_hz: np.ndarray | None = None) -> np.ndarray:
    """The central difference of steps h and 2 h, Richardson-extrapolated (error h^4)."""
    h = STEP * np.abs(f_hz) if step_hz is None else step_hz

    def slope(k: float) -> np.ndarray:
        return np.asarray((function(f_hz + k * h) - function(f_hz - k * h)) / (2 * k * h[:, None]))

    return (4 * slope(1.0) - slope(2.0)) / 3


@pytest.mark.parametrize("modal", [True, False], ids=["modal", "direct"])
@pytest.mark.parametrize(
    ("name", "nodes"),
    [("hierarchical_12bus", ("B3", "DG2.c")), ("droop_12bus", ("B4", "B9"))],  # droop: the frame turns
)
def test_the_closed_loops_slope_is_the_richardson_difference(name: str, nodes: tuple[str, ...], modal: bool) -> None:
    loop = closed_loop(mgflow.load_case(CASES / f"{name}.yaml"), nodes)
    assert loop.modal
    loop = dataclasses.replace(loop, modal=modal)
    f = np.concatenate([-np.geomspace(7.0, 9000.0, 25), np.geomspace(7.0, 9000.0, 25)])
    into, seen = np.array([0, 1, 0]), np.array([0, 1, 1])
    exact = loop.slopes_pu(f, into, seen)
    truth = _richardson(lambda g: loop.impedances_pu(g, into, seen), f)
    z = loop.impedances_pu(f, into, seen)
    scale = np.abs(truth) + np.abs(z) / np.abs(f)[:, None]  # |dZ/df| or, where it vanishes, |Z| / f
    assert np.all(np.abs(exact - truth) <= 1e-7 * scale)


def test_the_closed_loop_resonances_sit_between_the_signs_of_the_differenced_slope() -> None:
    """Each refined f0 with a half-power width (finite Q: its |Z| curved enough for the
    difference to resolve the slope 1e-10 away) against an independent truth: the slope of
    |Z| by the Richardson difference of Z changes sign between f0 (1 - 1e-10) and
    f0 (1 + 1e-10) (the central difference of the earlier refinement moved f0 by up to 5e-9)."""
    case = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    result = scan(case, ("B3", "DG2.c"), points=300, units="closed-loop")
    loop = closed_loop(case, ("B3", "DG2.c"))
    position = {"B3": 0, "DG2.c": 1}
    checked = 0
    for r in (r for r in result.resonances if np.isfinite(r.quality)):
        k = np.array([position[r.bus]])
        sides = r.f_hz * np.array([1.0 - SIDE, 1.0 + SIDE])

        def magnitude(g: np.ndarray, k: np.ndarray = k) -> np.ndarray:
            return np.abs(loop.impedances_pu(g, k, k))

        # Z varies on the scale of the distance to the frame's frequency (s = 0 there)
        near_frame = np.abs(sides - loop.at_zero.omega_frame_rad_s / (2 * np.pi))
        below, above = _richardson(magnitude, sides, STEP * np.minimum(sides, near_frame))[:, 0]
        if r.kind == "parallel":
            assert below > 0.0 > above, r
        else:
            assert below < 0.0 < above, r
        checked += 1
    assert checked >= 5
