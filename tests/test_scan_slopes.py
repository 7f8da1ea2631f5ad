"""The scan's exact dZ_kk/df (``scan.network.driving_points``: -w^T (dY/dnu) z from the
element laws' written derivatives, one factorization a point) against a second route: the
central difference of Z_kk from the grid's solve (``impedances``, many right-hand sides,
Richardson-extrapolated: its error h^4, far below the tolerance), on the 12-bus network and
on lab_3dg with a distributed line, a shunt reactor and a phase shifter (Y not symmetric:
the transposed solve), by the dense path and the sparse one; and the lockstep model steps
(``roots.polished``) the refinement takes them in."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st
from test_line_models import _lab_with_a_distributed_line

import mgflow
import mgflow.scan.network as scan_network_module
from mgflow.scan.network import ScanNetwork, scan_network
from mgflow.scan.roots import polished
from mgflow.scan.run import _passive_pairs, impedances

STEP = 1e-4  # relative: the central difference's, Richardson-extrapolated from it and twice it


def _differenced(sn: ScanNetwork, f_hz: np.ndarray, node: int, f_nom_hz: float) -> np.ndarray:
    def slope(h: float) -> np.ndarray:
        ahead = impedances(sn, f_hz * (1 + h) / f_nom_hz, np.array([node]))[:, 0]
        behind = impedances(sn, f_hz * (1 - h) / f_nom_hz, np.array([node]))[:, 0]
        return np.asarray((ahead - behind) / (2 * h * f_hz))

    return (4 * slope(STEP) - slope(2 * STEP)) / 3


@pytest.mark.parametrize("sparse", [False, True], ids=["dense", "sparse"])
@pytest.mark.parametrize(
    "case",
    [
        pytest.param(lambda: mgflow.load_case(CASES / "hierarchical_12bus.yaml"), id="hierarchical_12bus"),
        pytest.param(lambda: _lab_with_a_distributed_line(40.0), id="lab_3dg-distributed-reactor-shifter"),
    ],
)
def test_the_exact_slope_of_z_is_the_central_difference(case, sparse: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    if sparse:
        monkeypatch.setattr(scan_network_module, "DENSE_MAX", 0)  # the sparse LU route
    sn = scan_network(case())
    f_nom = sn.net.omega_nom_rad_s / (2 * math.pi)
    f_hz = np.geomspace(20.0, 8000.0, 23)
    slopes = _passive_pairs(sn, f_nom)
    checked = 0
    for node in sn.open_nodes:
        z, dz = slopes(f_hz, np.full(len(f_hz), node))
        truth = _differenced(sn, f_hz, int(node), f_nom)
        np.testing.assert_allclose(z, impedances(sn, f_hz / f_nom, np.array([node]))[:, 0], rtol=1e-12)
        scale = np.abs(truth) + np.abs(z) / f_hz  # |dZ/df| or, where it vanishes, |Z| / f
        assert np.all(np.abs(dz - truth) <= 1e-7 * scale), node
        # and the magnitude's slope the refinement takes the zero of
        d_abs = np.real(np.conj(z) * dz) / np.abs(z)
        assert np.all(np.abs(d_abs - np.real(np.conj(z) * truth) / np.abs(z)) <= 1e-7 * scale), node
        checked += 1
    assert checked >= 3
    assert sn.symmetric == (not np.any(np.imag(sn.net.branches.tap)))


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(0.01, 100.0), min_size=1, max_size=20),
    st.sampled_from([1, 3, 9]),
    st.sampled_from([1e-4, 1e-9, 1e-13]),
    st.sampled_from([None, 1.0, 2.0]),
)
def test_the_model_steps_settle_within_their_half_width(cs: list[float], power: int, tol: float, order) -> None:
    """Newton's steps on (x / r)^p - 1 from a start far off the root r (its closed form),
    the bracket unequal: every root they settle is within its half width of r, by the step
    (order None) or by the rate of the steps (linear, 1, or Newton's, 2)."""
    truth = np.array(cs)

    def step(x: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = x / truth[idx]
        return u**power - 1.0, -(u**power - 1.0) / (power * u ** (power - 1) / truth[idx])

    found, settled = polished(step, 2.5 * truth, 0.5 * truth, 3.0 * truth, tol * truth, 60, order=order)
    assert np.all(settled)
    assert np.all(np.abs(found - truth) <= tol * truth)


def test_a_bracket_without_its_root_is_left_to_the_guaranteed_method() -> None:
    """A residual of one sign across the bracket: the model's steps leave the root
    unsettled (nan) for ITP, at once where they stand on the end it lies beyond (the
    bracket closes there), else after their count."""
    calls: list[int] = []

    def step(x: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        calls.append(len(idx))
        return x - 5.0, -(x - 5.0)  # its root, 5, outside [1, 2]

    low, high, half_width = np.array([1.0, 1.0]), np.array([2.0, 2.0]), np.array([1e-9, 1e-9])
    found, settled = polished(step, np.array([2.0, 1.5]), low, high, half_width, 12)
    assert not np.any(settled) and np.all(np.isnan(found))
    assert calls == [2] + [1] * 11  # the one on the end: a single evaluation
