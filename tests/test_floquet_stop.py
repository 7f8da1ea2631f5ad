"""The block Jacobi-Davidson iteration of ``periodic/shooting.floquet`` stops at its
tolerance: a correction is a new direction by its share of its own length, whatever that
length (the corrections shrink with the residuals they correct; judged by their absolute
size, pss_9dg's last ones were dropped and the iteration ended at 1.16e-10 against 1e-10)."""

from __future__ import annotations

import dataclasses

import numpy as np
from conftest import prepared
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.periodic import shooting


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), exponent=st.floats(-14.0, 6.0))
def test_a_correction_is_new_by_its_share_of_its_length_at_any_size(seed: int, exponent: float) -> None:
    """Corrections z (complex, of real and complex vectors) against an orthonormal basis:
    the directions kept are the same for z and for z scaled by 10^exponent, and are the
    part of z outside the basis (its rank, by the singular values of the projected parts)."""
    rng = np.random.default_rng(seed)
    n, width = 60, 12
    basis, _ = np.linalg.qr(rng.standard_normal((n, width)))
    inside = basis @ rng.standard_normal((width, 3))
    outside = rng.standard_normal((n, 3))
    # three corrections with a new direction each, two that lie in the basis; the first two
    # of real vectors (imaginary parts of rounding's size)
    z = np.column_stack([outside + 1e-17j * rng.standard_normal((n, 3)), inside[:, :2] + 1j * inside[:, 1:]])
    z[:, 2] += 1j * rng.standard_normal(n)
    kept = shooting._orthonormal_against(basis, shooting._parts(z))
    scaled = shooting._orthonormal_against(basis, shooting._parts(z * 10.0**exponent))
    assert kept.shape[1] == scaled.shape[1] == 4  # 3 real parts + the third's imaginary part
    assert np.allclose(kept.T @ scaled, np.eye(4), atol=1e-8)  # the same directions
    assert np.allclose(basis.T @ scaled, 0.0, atol=1e-12)


def test_pss_9dg_multipliers_are_phis_formed_whole_and_the_residual_is_at_tol(pss_9dg_orbit, pss_9dg_phi) -> None:
    """The 10 largest multipliers by the block iteration against LAPACK's eigenvalues of Phi
    formed whole (209 products), to 1e-8; the residual it reports is at its tol 1e-10. The
    orbit is conftest's pss_9dg_orbit: pss(prepared(case)), the run's one solve of it; the
    Phi the dense path forms is the run's too (pss_9dg_phi: the block tangent on the basis at
    the orbit, which the dense path asks for and is handed)."""
    case, result = pss_9dg_orbit
    problem = prepared(case).problem
    assert result.floquet_residual <= 1e-10
    kept = len(problem.reduction.kept)
    asked: list[bool] = []

    def formed(x0: np.ndarray, directions: np.ndarray) -> np.ndarray:
        asked.append(np.array_equal(x0, result.x0) and np.array_equal(directions, problem.reduction.basis.toarray()))
        return np.asarray(pss_9dg_phi)

    whole, products, _ = shooting.floquet(
        dataclasses.replace(problem, block_tangent=formed), result.x0, 10, dense_max=kept
    )
    assert asked == [True]  # Phi on the basis, at the orbit, once
    assert products == kept
    assert np.max(np.abs(np.asarray(result.multipliers) - whole)) < 1e-8
