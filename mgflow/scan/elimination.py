"""Many complex symmetric matrices of one sparsity pattern factored at once, Y = L D L^T
without pivoting, each step of the elimination one array operation over every matrix: the
scan's refinement factors its points in lockstep batches this way (SuperLU's factorization
of one 1000-node admittance matrix costs about 0.4 ms, almost all of it per-column overhead
for a few thousand multiplications; here a batch costs its elimination tree's height in
array operations).

The columns are taken in a nested-dissection order (``dissection_order``), which keeps the
elimination tree shallow: the columns of one level of the tree do not touch each other,
so each level is eliminated in one step. Without pivoting the elimination is stable where
the pivots stay large against what they divide; a matrix whose multipliers grow beyond
GROWTH_MAX is reported (``Factors.stable``) for the caller to factor with pivoting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse import csgraph

from mgflow.network import ComplexArray, IntArray

GROWTH_MAX = 1e6  # |L| beyond it: the elimination's error grows with it, factor with pivoting
SMALL_PART = 16  # nodes below which a part is not dissected further (its order kept)


def dissection_order(graph: sp.csr_matrix) -> IntArray:
    """A nested-dissection order of a symmetric pattern's nodes: each connected part split
    by the middle level of a breadth-first search from a far node (two sweeps find one),
    the two sides ordered first and the separator after them."""
    order: list[IntArray] = []
    _dissect(graph, np.arange(graph.shape[0]), order)
    return np.concatenate(order) if order else np.zeros(0, dtype=np.int64)


def _dissect(graph: sp.csr_matrix, nodes: IntArray, order: list[IntArray]) -> None:
    if len(nodes) <= SMALL_PART:
        order.append(nodes)
        return
    sub = graph[nodes][:, nodes]
    count, label = csgraph.connected_components(sub, directed=False)
    if count > 1:
        for part in range(count):
            _dissect(graph, nodes[label == part], order)
        return
    far = 0
    for _ in range(2):
        depth = csgraph.shortest_path(sub, indices=far, unweighted=True, directed=False).astype(np.int64)
        far = int(np.argmax(depth))
    middle = int(np.searchsorted(np.cumsum(np.bincount(depth)), len(nodes) / 2))
    middle = min(max(middle, 1), int(depth.max()) - 1)
    if middle < 1:  # a clique-like part: no level splits it
        order.append(nodes)
        return
    _dissect(graph, nodes[depth < middle], order)
    _dissect(graph, nodes[depth > middle], order)
    order.append(nodes[depth == middle])


@dataclass(frozen=True)
class _Level:
    """One level of the elimination tree: its columns' multipliers (slots, their pivot's
    slot) and their updates to the columns above, grouped by target (``reduceat``)."""

    multiplier: IntArray
    pivot: IntArray
    left: IntArray  # update: V[target] -= l[left] m[right], of the level's multipliers l = m / d
    right: IntArray
    target: IntArray  # distinct, each summing the updates from its start on
    start: IntArray
    # the triangular solves: y[row] -= L[row, column] y[column] (forward), the reverse after
    entry: IntArray
    row: IntArray
    column: IntArray
    forward_row: IntArray  # distinct rows, each summing from its start on
    forward_start: IntArray
    backward_column: IntArray  # distinct columns, each summing from its start on
    backward_start: IntArray
    backward_order: IntArray  # the entries sorted by column


@dataclass(frozen=True)
class Factors:
    values: ComplexArray  # (slots, matrices): D on the first n slots, then L's entries
    stable: NDArray[np.bool_]  # (matrices,): multipliers within GROWTH_MAX


@dataclass(frozen=True)
class Elimination:
    """The symbolic factorization of a symmetric pattern (CSC, lower and upper entries
    both) in the order it is given: where each stored entry goes and the levels' steps."""

    n: int
    n_slots: int
    lower: IntArray  # the stored entries on or below the diagonal
    into: IntArray  # their slots
    levels: tuple[_Level, ...]

    def factor(self, lower: ComplexArray) -> Factors:
        """L D L^T of each matrix: ``lower`` (entries, matrices), the pattern's stored
        entries on or below the diagonal (``Elimination.lower``), a column a matrix."""
        v = np.zeros((self.n_slots, lower.shape[1]), dtype=complex)
        v[self.into] = lower
        for level in self.levels:
            if len(level.multiplier):
                m = v[level.multiplier]
                scaled = m / v[level.pivot]
                v[level.multiplier] = scaled
                v[level.target] -= np.add.reduceat(scaled[level.left] * m[level.right], level.start, axis=0)
        with np.errstate(invalid="ignore"):
            growth = np.max(np.abs(v[self.n :]), axis=0, initial=0.0)
            stable = np.isfinite(growth) & (growth <= GROWTH_MAX) & np.all(np.isfinite(v[: self.n]), axis=0)
        return Factors(v, stable)

    def solve(self, factors: Factors, rhs: ComplexArray) -> ComplexArray:
        """Y x = rhs for each matrix, rhs and x (n, matrices)."""
        v, y = factors.values, np.array(rhs, dtype=complex)
        for level in self.levels:
            if len(level.entry):
                y[level.forward_row] -= np.add.reduceat(v[level.entry] * y[level.column], level.forward_start, axis=0)
        y /= v[: self.n]
        for level in reversed(self.levels):
            if len(level.entry):
                order = level.backward_order
                products = v[level.entry[order]] * y[level.row[order]]
                y[level.backward_column] -= np.add.reduceat(products, level.backward_start, axis=0)
        return np.asarray(y)


def elimination(indptr: NDArray[np.int32], indices: NDArray[np.int32], n: int) -> Elimination:
    """The plan for a symmetric pattern: each column's structure in L (its own lower entries
    and its children's, the elimination tree's parent its first), the levels bottom-up."""
    columns = np.repeat(np.arange(n), np.diff(indptr))
    structure: list[list[int]] = []
    children: list[list[int]] = [[] for _ in range(n)]
    height = np.zeros(n, dtype=np.int64)
    for k in range(n):
        rows = {int(i) for i in indices[indptr[k] : indptr[k + 1]] if i > k}
        for child in children[k]:
            rows.update(i for i in structure[child] if i != k)
        structure.append(sorted(rows))
        if rows:
            parent = structure[k][0]
            children[parent].append(k)
            height[parent] = max(height[parent], height[k] + 1)
    slot = {(k, k): k for k in range(n)}
    for k in range(n):
        for i in structure[k]:
            slot[(i, k)] = len(slot)
    lower = np.flatnonzero(indices >= columns)
    into = np.array([slot[(int(indices[e]), int(columns[e]))] for e in lower], dtype=np.int64)
    levels = tuple(_level(np.flatnonzero(height == h), structure, slot) for h in range(int(height.max(initial=0)) + 1))
    return Elimination(n, len(slot), lower, into, levels)


def _level(columns: IntArray, structure: list[list[int]], slot: dict[tuple[int, int], int]) -> _Level:
    left: list[int] = []
    right: list[int] = []
    target: list[int] = []
    entry: list[int] = []
    row: list[int] = []
    column: list[int] = []
    for k in (int(c) for c in columns):
        rows, first = structure[k], len(entry)  # the column's entries: first, first + 1, ...
        for x, i in enumerate(rows):
            entry.append(slot[(i, k)])
            row.append(i)
            column.append(k)
            for y, j in enumerate(rows[: x + 1]):
                left.append(first + x)
                right.append(first + y)
                target.append(slot[(i, j)])
    by_target = np.argsort(np.array(target, dtype=np.int64), kind="stable")
    targets, start = np.unique(np.array(target, dtype=np.int64)[by_target], return_index=True)
    entry_a, row_a, column_a = (np.array(values, dtype=np.int64) for values in (entry, row, column))
    by_row = np.argsort(row_a, kind="stable")
    forward_row, forward_start = np.unique(row_a[by_row], return_index=True)
    by_column = np.argsort(column_a, kind="stable")
    backward_column, backward_start = np.unique(column_a[by_column], return_index=True)
    return _Level(
        multiplier=entry_a,
        pivot=column_a,
        left=np.array(left, dtype=np.int64)[by_target],
        right=np.array(right, dtype=np.int64)[by_target],
        target=targets,
        start=start,
        entry=entry_a[by_row],
        row=row_a[by_row],
        column=column_a[by_row],
        forward_row=forward_row,
        forward_start=forward_start,
        backward_column=backward_column,
        backward_start=backward_start,
        backward_order=_reorder(by_row, by_column),
    )


def _reorder(first: IntArray, second: IntArray) -> IntArray:
    """Positions in the ``first`` ordering of the entries taken in the ``second`` one."""
    place = np.empty(len(first), dtype=np.int64)
    place[first] = np.arange(len(first))
    return place[second]
