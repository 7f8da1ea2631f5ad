"""Sparse LU solves for a Newton iteration whose Jacobian keeps one sparsity pattern.

SuperLU spends about half of each factorization choosing a fill-reducing ordering, and
on some networks its minimum-degree ordering of the whole Jacobian fills in badly. The
power-flow Jacobian has the structure of the network graph in 2x2 blocks, so the order
is chosen once on the graph (minimum degree on Y's pattern), each node's P and Q rows
and angle and magnitude columns taken together, the few network-wide unknowns (nu,
u_v) last. Each iteration then permutes the matrix by a stored index into its data and
factors it in that order, threshold pivoting preferring the diagonal.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mgflow.network import FloatArray, IntArray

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


class OrderedSolver:
    """Solves J x = b with rows taken in ``row_order`` and columns in ``col_order``."""

    def __init__(self, row_order: IntArray, col_order: IntArray) -> None:
        self._rows = row_order
        self._cols = col_order
        self._pattern: tuple[IntArray, IntArray] | None = None
        self._data_index: IntArray = np.zeros(0, dtype=np.int64)
        self._permuted: sp.csc_array | None = None

    def solve(self, matrix: sp.csc_array, rhs: FloatArray) -> FloatArray:
        """x with matrix @ x = rhs; raises RuntimeError when the matrix is singular."""
        if not self._same_pattern(matrix):
            self._prepare(matrix)
        assert self._permuted is not None
        self._permuted.data = matrix.data[self._data_index]
        lu = spla.splu(self._permuted, permc_spec="NATURAL", diag_pivot_thresh=_PIVOT_THRESHOLD, options=_OPTIONS)
        x = np.empty_like(rhs)
        x[self._cols] = lu.solve(rhs[self._rows])
        return x

    def _same_pattern(self, matrix: sp.csc_array) -> bool:
        if self._pattern is None:
            return False
        indptr, indices = self._pattern
        return np.array_equal(matrix.indptr, indptr) and np.array_equal(matrix.indices, indices)

    def _prepare(self, matrix: sp.csc_array) -> None:
        """Where each entry of a matrix with this pattern lands after the permutation."""
        numbered = sp.csc_array(
            (np.arange(1, matrix.nnz + 1, dtype=float), matrix.indices, matrix.indptr), shape=matrix.shape
        )
        permuted = sp.csc_array(numbered[self._rows][:, self._cols])
        permuted.sort_indices()
        self._data_index = permuted.data.astype(np.int64) - 1
        self._permuted = permuted
        self._pattern = (matrix.indptr.copy(), matrix.indices.copy())
