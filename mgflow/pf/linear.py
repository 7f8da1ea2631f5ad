"""Sparse LU solves for a Newton iteration whose Jacobian keeps one sparsity pattern.

SuperLU spends about half of each factorization choosing a fill-reducing ordering. The
ordering depends on the pattern only, so it is chosen once (minimum degree on A + A^T,
which suits the structurally symmetric power-flow Jacobian) and reused: later matrices
are permuted symmetrically by a stored index into their data array and factored in
natural order, with threshold pivoting preferring the diagonal.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mgflow.network import FloatArray, IntArray

_PIVOT_THRESHOLD = 0.01  # take the diagonal unless it is 100 times below the column's largest entry
_OPTIONS = {"SymmetricMode": True}


class ReusedOrderingSolver:
    def __init__(self) -> None:
        self._indices: IntArray | None = None
        self._indptr: IntArray | None = None
        self._order: IntArray = np.zeros(0, dtype=np.int64)
        self._data_index: IntArray = np.zeros(0, dtype=np.int64)
        self._permuted: sp.csc_array | None = None

    def solve(self, matrix: sp.csc_array, rhs: FloatArray) -> FloatArray:
        """x with matrix @ x = rhs; raises RuntimeError when the matrix is singular."""
        if not self._same_pattern(matrix):
            return self._first(matrix, rhs)
        assert self._permuted is not None
        self._permuted.data = matrix.data[self._data_index]
        try:
            lu = spla.splu(self._permuted, permc_spec="NATURAL", diag_pivot_thresh=_PIVOT_THRESHOLD, options=_OPTIONS)
        except RuntimeError:
            return self._first(matrix, rhs)  # the stored order met a zero pivot: choose again
        x = np.empty_like(rhs)
        x[self._order] = lu.solve(rhs[self._order])
        return x

    def _same_pattern(self, matrix: sp.csc_array) -> bool:
        return (
            self._indices is not None
            and self._indptr is not None
            and matrix.indices.shape == self._indices.shape
            and np.array_equal(matrix.indptr, self._indptr)
            and np.array_equal(matrix.indices, self._indices)
        )

    def _first(self, matrix: sp.csc_array, rhs: FloatArray) -> FloatArray:
        lu = spla.splu(matrix, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=_PIVOT_THRESHOLD, options=_OPTIONS)
        # Pr A Pc = L U: row i of A goes to perm_r[i], column j to perm_c[j]. Reuse the
        # column order on both sides.
        order = np.argsort(lu.perm_c)
        numbered = sp.csc_array((np.arange(1, matrix.nnz + 1, dtype=float), matrix.indices, matrix.indptr), shape=matrix.shape)
        permuted = sp.csc_array(numbered[order][:, order])
        permuted.sort_indices()
        self._data_index = permuted.data.astype(np.int64) - 1
        self._permuted = permuted
        self._order = order
        self._indices = matrix.indices.copy()
        self._indptr = matrix.indptr.copy()
        return lu.solve(rhs)
