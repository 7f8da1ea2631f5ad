"""Linear solves for a Newton iteration whose Jacobian keeps one sparsity pattern.

Large systems: SuperLU spends about half of each factorization choosing a fill-reducing
ordering, and on some networks its minimum-degree ordering of the whole Jacobian fills
in badly. The power-flow Jacobian has the structure of the network graph in 2x2 blocks,
so the order is chosen once on the graph (minimum degree on Y's pattern), each node's
P and Q rows and angle and magnitude columns together, the few network-wide unknowns
(nu, u_v) last. Each iteration permutes the entries by a stored index and factors in
that order, threshold pivoting preferring the diagonal.

Small systems: below a few hundred unknowns a dense LU is faster than any sparse
bookkeeping.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg.lapack import dgesv

from mgflow.errors import SingularMatrixError
from mgflow.network import FloatArray, IntArray

if TYPE_CHECKING:
    from mgflow.pf.formulation import JacobianPattern

DENSE_MAX_SIZE = 200
_PIVOT_THRESHOLD = 0.01  # take the diagonal unless it is 100 times below the column's largest entry
_OPTIONS = {"SymmetricMode": True}


def graph_order(pattern_rows: IntArray, pattern_cols: IntArray, n: int) -> IntArray:
    """Minimum-degree elimination order of the nodes of a symmetric graph."""
    degree = np.bincount(pattern_rows, minlength=n).astype(float)
    # Ones on the pattern and degree + 1 on the diagonal: strictly diagonally dominant, so
    # SuperLU factors it without trouble and only its ordering is kept.
    off = pattern_rows != pattern_cols
    matrix = sp.csc_array(
        (
            np.concatenate([np.ones(int(off.sum())), degree + 1.0]),
            (np.concatenate([pattern_rows[off], np.arange(n)]), np.concatenate([pattern_cols[off], np.arange(n)])),
        ),
        shape=(n, n),
    )
    lu = spla.splu(matrix, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=_OPTIONS)
    order: IntArray = np.argsort(lu.perm_c)
    return order


class DenseSolver:
    def __init__(self, pattern: JacobianPattern) -> None:
        self._pattern = pattern

    def solve(self, data: FloatArray, rhs: FloatArray) -> FloatArray:
        # LAPACK's gesv itself: the numpy and scipy wrappers cost more than a small solve.
        _, _, x, info = dgesv(self._pattern.to_dense(data), rhs)
        if info != 0:
            raise SingularMatrixError(f"exactly singular (LAPACK dgesv info {info})")
        solution: FloatArray = x
        return solution


class OrderedSparseSolver:
    """Solves J x = b with rows taken in ``row_order`` and columns in ``col_order``."""

    def __init__(self, pattern: JacobianPattern, row_order: IntArray, col_order: IntArray) -> None:
        self._rows = row_order
        self._cols = col_order
        numbered = sp.csc_array(
            (np.arange(1, pattern.nnz + 1, dtype=float), pattern.indices, pattern.indptr),
            shape=(pattern.size, pattern.size),
        )
        permuted = sp.csc_array(numbered[row_order][:, col_order])
        permuted.sort_indices()
        self._data_index = permuted.data.astype(np.int64) - 1
        self._permuted = permuted

    def solve(self, data: FloatArray, rhs: FloatArray) -> FloatArray:
        self._permuted.data = data[self._data_index]
        try:
            lu = spla.splu(self._permuted, permc_spec="NATURAL", diag_pivot_thresh=_PIVOT_THRESHOLD, options=_OPTIONS)
        except RuntimeError as exc:  # SuperLU: "Factor is exactly singular"
            raise SingularMatrixError(str(exc)) from None
        x = np.empty_like(rhs)
        x[self._cols] = lu.solve(rhs[self._rows])
        return x
