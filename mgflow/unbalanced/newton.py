"""Newton's method on the phase-coordinate node equations, current-injection form.

Every conductor of every bus is a node whose voltage to ground is an unknown, except those an
ideal source holds (``fixed``; a source with an impedance is a Thevenin equivalent whose
Norton current the caller gives), and the equations are Kirchhoff's current law at each free
node,

    F(V) = Y V + I_load(V) - I_source = 0,

with Y the sum of the elements' primitive admittances and I_load the currents the loads draw
by their kinds' laws of |V| (``mgflow.kinds``: the balanced power flow's laws, written once).
A load's current is not holomorphic in V (it depends on |V| and on conj(V)), so the Jacobian
is assembled from the two Wirtinger derivatives dI/dV and dI/dconj(V) into the real system
in (Re V, Im V).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mgflow.errors import ConvergenceError
from mgflow.kinds.base import LoadKind

GROUND = -1  # the node index of the earth, whose voltage is zero by definition


@dataclass(frozen=True)
class LoadGroup:
    """Loads of one kind, each between two nodes (``node_to`` may be GROUND), drawing its
    kind's law of v = |V_from - V_to| / v_base_v with (p_w, q_var) the power at v = 1."""

    kind: LoadKind
    node_from: np.ndarray
    node_to: np.ndarray
    v_base_v: np.ndarray
    p_w: np.ndarray
    q_var: np.ndarray
    parameters: tuple[np.ndarray, ...] = ()
    nu: float = 1.0  # the frequency (p.u.) the laws see


@dataclass(frozen=True)
class PhaseEquations:
    """The node equations of a phase-coordinate network."""

    y: sp.csr_array  # complex, n x n, siemens
    i_source_a: np.ndarray  # complex, n: the sources' Norton currents into the nodes, A
    v_base_v: np.ndarray  # n: each node's base voltage, V (mismatches are scaled by it)
    s_base_va: float  # the power base of the mismatch, VA
    loads: Sequence[LoadGroup] = ()
    fixed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # ideal sources' nodes
    v_fixed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))  # their voltages, V


@dataclass(frozen=True)
class PhaseSolution:
    v: np.ndarray  # complex node voltages to ground, V
    iterations: int
    mismatch_pu: float  # the largest |F_k| v_base_k / s_base at the solution
    history_pu: tuple[float, ...]
    elapsed_s: float
    pattern: JacobianPattern | None = None  # the Jacobian's, for a next solve of the same structure
    factorizations: int = 0  # of the Jacobian (fewer than the iterations where chord steps reuse one)


@dataclass(frozen=True, eq=False)
class _LoadTable:
    """Every load group's units end to end (the groups in turn), so that one evaluation serves
    them all: only each kind's law is called per group; the drops, currents, derivatives and
    injections are one array operation each (on IEEE 123's three groups they were a third of
    an evaluation's time, done per group)."""

    groups: tuple[LoadGroup, ...]
    bounds: tuple[int, ...]  # group k's units are bounds[k]:bounds[k + 1]
    node_from: np.ndarray
    node_to: np.ndarray  # GROUND (-1) picks the zero appended to V
    v_base_v: np.ndarray
    p_w: np.ndarray
    q_var: np.ndarray
    into: np.ndarray  # the node each unit's current enters (from) or leaves (to, where not GROUND),
    taken: np.ndarray  # its unit and sign, per group from-ends then to-ends (np.add.at's order)
    sign: np.ndarray

    @property
    def size(self) -> int:
        return self.bounds[-1]


def _load_table(loads: Sequence[LoadGroup]) -> _LoadTable:
    groups = tuple(loads)
    bounds = tuple(int(b) for b in np.cumsum([0, *(g.node_from.size for g in groups)]))
    into, taken, sign = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)], [np.zeros(0)]
    for g, first in zip(groups, bounds, strict=False):
        grounded = g.node_to == GROUND
        to = np.flatnonzero(~grounded)
        into += [g.node_from, g.node_to[to]]
        taken += [first + np.arange(g.node_from.size), first + to]
        sign += [np.ones(g.node_from.size), -np.ones(to.size)]

    def joined(arrays: list[np.ndarray], dtype: type) -> np.ndarray:
        return np.concatenate([np.zeros(0, dtype=dtype), *arrays]).astype(dtype)

    return _LoadTable(
        groups,
        bounds,
        joined([g.node_from for g in groups], np.int64),
        joined([g.node_to for g in groups], np.int64),
        joined([g.v_base_v for g in groups], float),
        joined([g.p_w for g in groups], float),
        joined([g.q_var for g in groups], float),
        joined(into, np.int64),
        joined(taken, np.int64),
        joined(sign, float),
    )


@dataclass(frozen=True)
class _LoadPoint:
    """The loads at one V: each unit's voltage drop, its magnitude, the law's power and its slope
    d S / d|V| (per volt), and the current drawn."""

    drop: np.ndarray
    mag: np.ndarray
    s_va: np.ndarray
    ds_dv: np.ndarray
    current: np.ndarray


def _drops(v: np.ndarray, node_from: np.ndarray, node_to: np.ndarray) -> np.ndarray:
    v_ground = np.append(v, 0.0)  # index -1 (GROUND) is the earth's zero
    result: np.ndarray = v_ground[node_from] - v_ground[node_to]
    return result


def voltage_drop(v: np.ndarray, group: LoadGroup) -> np.ndarray:
    """Each load's voltage across it, V_from - V_to."""
    return _drops(v, group.node_from, group.node_to)


def _load_point(table: _LoadTable, v: np.ndarray) -> _LoadPoint:
    drop = _drops(v, table.node_from, table.node_to)
    mag = np.abs(drop)
    v_pu = mag / table.v_base_v
    laws = np.empty((4, table.size))
    for g, first, last in zip(table.groups, table.bounds, table.bounds[1:], strict=False):
        # The laws are linear in (p, q): evaluated at unit powers and scaled, a row with p = 0 and
        # q != 0 draws its own law's Q.
        for row, law in zip(laws, g.kind.law_and_slope(v_pu[first:last], g.nu, 1.0, 1.0, *g.parameters), strict=True):
            row[first:last] = law
    p_pu, q_pu, dp_dv, dq_dv = laws
    s_va = table.p_w * p_pu + 1j * table.q_var * q_pu
    ds_dv = (table.p_w * dp_dv + 1j * table.q_var * dq_dv) / table.v_base_v
    return _LoadPoint(drop, mag, s_va, ds_dv, np.conj(s_va / drop))


def _load_derivatives(point: _LoadPoint) -> tuple[np.ndarray, np.ndarray]:
    """dI/dV and dI/dconj(V) of each unit's current with respect to its voltage drop V."""
    drop, mag = point.drop, point.mag
    # d|V|/dV = conj(V) / (2|V|), d|V|/dconj(V) = V / (2|V|); I = conj(S(|V|)) / conj(V).
    di_dmag = np.conj(point.ds_dv) / np.conj(drop)
    di_dv = di_dmag * np.conj(drop) / (2.0 * mag)
    di_dvc = di_dmag * drop / (2.0 * mag) - np.conj(point.s_va) / np.conj(drop) ** 2
    return di_dv, di_dvc


def load_currents(v: np.ndarray, group: LoadGroup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The current each load draws (from ``node_from`` to ``node_to``, A) and its Wirtinger
    derivatives dI/dV and dI/dconj(V) with respect to its voltage drop V."""
    point = _load_point(_load_table((group,)), v)
    return point.current, *_load_derivatives(point)


# d I_f / d V_f = d, d I_f / d V_t = -d, d I_t / d V_f = -d, d I_t / d V_t = d, for a load from f to t.
_LOAD_STAMP = ((0, 0, 1.0), (0, 1, -1.0), (1, 0, -1.0), (1, 1, 1.0))


def _injected(table: _LoadTable, current: np.ndarray, n_node: int) -> np.ndarray:
    """The loads' currents summed into their nodes (in np.add.at's order: the same sums)."""
    injected = np.empty(n_node, dtype=complex)
    injected.real = np.bincount(table.into, current.real[table.taken] * table.sign, n_node)
    injected.imag = np.bincount(table.into, current.imag[table.taken] * table.sign, n_node)
    return injected


def residual(eq: PhaseEquations, v: np.ndarray) -> np.ndarray:
    """F(V): the current leaving each node that nothing supplies, A (at a fixed node: the
    current its ideal source supplies)."""
    table = _load_table(eq.loads)
    result: np.ndarray = eq.y @ v + _injected(table, _load_point(table, v).current, v.size) - eq.i_source_a
    return result


def mismatch_pu(eq: PhaseEquations, f: np.ndarray, free: np.ndarray) -> float:
    """The largest current mismatch of the free nodes in p.u. of each one's base current,
    s_base / v_base (not |V conj(F)|, which vanishes at V = 0 however wrong the currents are)."""
    return float(np.max(np.abs(f) * eq.v_base_v[free], initial=0.0) / eq.s_base_va)


# Up to this many real unknowns a dense LU beats SuperLU's set-up (the IEEE 13-node feeder has 82).
DENSE_MAX_UNKNOWNS = 160


def real_entries(row: np.ndarray, col: np.ndarray, n_free: int) -> tuple[np.ndarray, np.ndarray]:
    """Where the four real entries d(Re F, Im F)/d(Re V, Im V) of complex entries at free (row, col)
    land in the real system, in ``real_values``'s order."""
    rows = np.concatenate([row, row, row + n_free, row + n_free])
    cols = np.concatenate([col, col + n_free, col, col + n_free])
    return rows, cols


def real_values(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The real Jacobian's entries from A = dF/dV and B = dF/dconj(V): ReRe, ReIm, ImRe, ImIm."""
    plus, minus = a + b, a - b
    return np.concatenate([plus.real, -minus.imag, plus.imag, minus.real])


Solver = Callable[[np.ndarray], np.ndarray]  # J^-1 rhs by a factorization of J


class _ColumnOrder:
    """SuperLU's fill-reducing column order of a pattern, found by its first factorization and kept
    for the next ones (ordering is a third of the factorization's time on the 8500-node feeder):
    the columns are gathered into that order and SuperLU told to keep it (NATURAL)."""

    def __init__(self) -> None:
        self.columns: np.ndarray | None = None  # column k of the ordered matrix is column columns[k]
        self.gather = np.zeros(0, dtype=np.int64)  # the values' order in the ordered matrix
        self.indptr = np.zeros(0, dtype=np.int32)
        self.indices = np.zeros(0, dtype=np.int32)

    def factor(self, indptr: np.ndarray, indices: np.ndarray, values: np.ndarray) -> Solver:
        size = indptr.size - 1
        if self.columns is None:
            lu = spla.splu(sp.csc_array((values, indices, indptr), shape=(size, size)), permc_spec="MMD_AT_PLUS_A")
            self._keep(np.argsort(lu.perm_c), indptr, indices)
            return lambda rhs: np.asarray(lu.solve(rhs))
        ordered = spla.splu(
            sp.csc_array((values[self.gather], self.indices, self.indptr), shape=(size, size)), permc_spec="NATURAL"
        )
        columns = self.columns

        def solved(rhs: np.ndarray) -> np.ndarray:
            x = np.empty(size)
            x[columns] = ordered.solve(rhs)
            return x

        return solved

    def _keep(self, columns: np.ndarray, indptr: np.ndarray, indices: np.ndarray) -> None:
        counts = np.diff(indptr)[columns]
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.gather = np.repeat(indptr[columns] - self.indptr[:-1], counts) + np.arange(int(self.indptr[-1]))
        self.indices = indices[self.gather]
        self.columns = columns


@dataclass(frozen=True, eq=False)
class JacobianPattern:
    """The real Jacobian's sparsity over the free nodes (CSC) for one structure of equations (Y's
    sparsity, the fixed nodes, the loads' nodes), with the slot of each of Y's entries and of each
    load derivative in it: a Newton iteration only sums values into slots (no sparse matrix is
    built, added or sliced), and equations of the same structure (other taps, other powers) reuse it."""

    free: np.ndarray  # the free nodes, in the order of the unknowns
    indptr: np.ndarray
    indices: np.ndarray
    y_keep: np.ndarray  # which of Y's stored entries join two free nodes
    y_slot: np.ndarray  # the slots of their real values (``real_values`` order)
    load_unit: np.ndarray  # the load unit (in ``_LoadTable`` order) of each derivative kept (both ends free)
    load_sign: np.ndarray  # its sign
    load_order: np.ndarray  # the real values of all (``real_values`` order) gathered group by group
    load_slot: np.ndarray  # the slots of every group's real values, groups in turn
    dense_slot: np.ndarray | None  # a small system's: each slot's place in the dense row-major matrix
    structure: tuple[np.ndarray, ...]  # what it was built from: Y's indptr, indices, the fixed and load nodes
    order: _ColumnOrder = field(default_factory=_ColumnOrder)
    _table: list[tuple[Sequence[LoadGroup], _LoadTable]] = field(default_factory=list)  # the last loads'

    def load_table(self, loads: Sequence[LoadGroup]) -> _LoadTable:
        """The loads' table, kept for the same loads (a control loop's equations share theirs)."""
        if not self._table or self._table[0][0] is not loads:
            self._table[:] = [(loads, _load_table(loads))]
        return self._table[0][1]

    @property
    def n_unknowns(self) -> int:
        return 2 * self.free.size

    @property
    def chords(self) -> bool:
        """Whether a Newton on it keeps factorizations (chord steps): a sparse one's, see CHORD_RATE."""
        return self.dense_slot is None

    def fits(self, eq: PhaseEquations) -> bool:
        """Whether ``eq`` has the structure the pattern was built from."""
        mine = _structure(eq)
        return len(mine) == len(self.structure) and all(
            np.array_equal(a, b) for a, b in zip(mine, self.structure, strict=True)
        )


def _structure(eq: PhaseEquations) -> tuple[np.ndarray, ...]:
    ends = [end for g in eq.loads for end in (g.node_from, g.node_to)]
    return (eq.y.indptr, eq.y.indices, np.asarray(eq.fixed), *ends)


def jacobian_pattern(eq: PhaseEquations) -> JacobianPattern:
    """The Jacobian's pattern for ``eq``'s structure (fixed nodes are no unknowns)."""
    n = eq.y.shape[0]
    free = np.setdiff1d(np.arange(n), eq.fixed)
    position = np.full(n + 1, -1, dtype=np.int64)  # node -> unknown; the last entry is GROUND's
    position[free] = np.arange(free.size)
    y = eq.y.tocoo()  # its entries in the order of eq.y.data
    y_row, y_col = position[y.row], position[y.col]
    y_keep = (y_row >= 0) & (y_col >= 0)
    entries = [real_entries(y_row[y_keep], y_col[y_keep], free.size)]
    units, signs, counts, first = [], [], [], 0
    for group in eq.loads:
        ends = (position[group.node_from], position[group.node_to])
        kept = [(np.flatnonzero((ends[rr] >= 0) & (ends[cc] >= 0)), rr, cc, sign) for rr, cc, sign in _LOAD_STAMP]
        units.append(first + np.concatenate([unit for unit, *_ in kept]))
        signs.append(np.concatenate([np.full(unit.size, sign) for unit, _, _, sign in kept]))
        counts.append(units[-1].size)
        first += group.node_from.size
        rows = np.concatenate([ends[rr][unit] for unit, rr, _, _ in kept])
        cols = np.concatenate([ends[cc][unit] for unit, _, cc, _ in kept])
        entries.append(real_entries(rows, cols, free.size))
    size = 2 * free.size
    keys, slot = np.unique(np.concatenate([c * size + r for r, c in entries]), return_inverse=True)
    n_y = entries[0][0].size
    rows_of_keys, cols_of_keys = keys % size, keys // size
    return JacobianPattern(
        free,
        np.searchsorted(cols_of_keys, np.arange(size + 1)).astype(np.int32),
        rows_of_keys.astype(np.int32),
        y_keep,
        slot[:n_y],
        np.concatenate([np.zeros(0, dtype=np.int64), *units]),
        np.concatenate([np.zeros(0), *signs]),
        _group_by_group(counts),
        slot[n_y:],
        rows_of_keys * size + cols_of_keys if size <= DENSE_MAX_UNKNOWNS else None,
        tuple(a.copy() for a in _structure(eq)),
    )


def _group_by_group(counts: list[int]) -> np.ndarray:
    """The gather from ``real_values`` of every group's derivatives at once (four blocks, each all
    groups' in turn) to each group's four blocks in turn, the order of the pattern's load slots."""
    total, starts = sum(counts), np.cumsum([0, *counts])
    return np.concatenate(
        [np.zeros(0, dtype=np.int64)]
        + [block * total + start + np.arange(n) for start, n in zip(starts, counts, strict=False) for block in range(4)]
    )


def _load_values(pattern: JacobianPattern, point: _LoadPoint) -> np.ndarray:
    """The loads' real Jacobian values at ``point`` in ``pattern.load_slot``'s order."""
    di_dv, di_dvc = _load_derivatives(point)
    unit, sign = pattern.load_unit, pattern.load_sign
    values: np.ndarray = real_values(sign * di_dv[unit], sign * di_dvc[unit])[pattern.load_order]
    return values


def _y_values(eq: PhaseEquations, pattern: JacobianPattern) -> np.ndarray:
    """Y's part of the Jacobian's values (the same at every iteration)."""
    y = eq.y.data[pattern.y_keep]
    return np.bincount(pattern.y_slot, real_values(y, np.zeros_like(y)), pattern.indices.size)


def _values(pattern: JacobianPattern, y_values: np.ndarray, load_values: np.ndarray) -> np.ndarray:
    result: np.ndarray = y_values + np.bincount(pattern.load_slot, load_values, y_values.size)
    return result


def jacobian(eq: PhaseEquations, v: np.ndarray, pattern: JacobianPattern | None = None) -> sp.csc_array:
    """d(Re F, Im F)/d(Re V, Im V) over the free nodes at V (the unknowns: Re V of the free nodes
    in ``pattern.free``'s order, then their Im V)."""
    pattern = jacobian_pattern(eq) if pattern is None else pattern
    values = _values(pattern, _y_values(eq, pattern), _load_values(pattern, _load_point(_load_table(eq.loads), v)))
    return sp.csc_array((values, pattern.indices, pattern.indptr), shape=(pattern.n_unknowns,) * 2)


def _singular(size: int) -> Solver:
    def solved(rhs: np.ndarray) -> np.ndarray:
        return np.full(size, np.nan)

    return solved


def _factor(pattern: JacobianPattern, values: np.ndarray) -> Solver:
    """J's solver: a dense LU for a small system, else SuperLU's; NaN where J is singular (the
    Newton then stops as not converged, as it did on spsolve's NaN)."""
    size = pattern.n_unknowns
    if pattern.dense_slot is not None:
        dense = np.zeros(size * size)
        dense[pattern.dense_slot] = values
        matrix = dense.reshape(size, size)

        def solved(rhs: np.ndarray) -> np.ndarray:
            try:
                return np.asarray(np.linalg.solve(matrix, rhs))
            except np.linalg.LinAlgError:  # singular: LAPACK's word for it
                return _singular(size)(rhs)

        return solved
    try:
        return pattern.order.factor(pattern.indptr, pattern.indices, values)
    except RuntimeError:  # singular: SuperLU's word for it
        return _singular(size)


# A sparse Jacobian's factorization is kept (chord steps) while each step cuts the mismatch by at least
# this factor, and made anew at the present V where one does not: on IEEE 123 a factorization costs some
# three load evaluations, and the regulators' loop takes 6 factorizations in place of 12 (8500-node: 9 in
# place of 16). The feeders' chord steps contract steadily by 0.07-0.2 each; a threshold near those
# rates would flip between the two behaviours on small changes. A small system's dense LU costs less
# than an evaluation: it is made at every step.
CHORD_RATE = 0.5
# A chord step cuts the error by its rate where a Newton step squares it, and what it leaves can lie where
# the mismatch shows it least: on the 8500-node feeder (1 MVA mismatch base), a chord iterate below the
# tolerance (6e-9) stood 7e-7 p.u. from the Newton's root on its 120 V secondaries; one more chord step
# left 1e-8 (two: 3e-9, but 13 % more work on IEEE 123). A chord iterate below the tolerance takes this
# many more chord steps (an evaluation and a solve each), its mismatch checked after each.
CHORD_EXTRA = 1


def _refactor(pattern: JacobianPattern, history: list[float]) -> bool:
    return not pattern.chords or len(history) < 2 or history[-1] > CHORD_RATE * history[-2]


def solve(
    eq: PhaseEquations, v0: np.ndarray, tol_pu: float, max_iter: int, pattern: JacobianPattern | None = None
) -> PhaseSolution:
    """Newton from ``v0`` until every node's current mismatch is below tol_pu of its base
    current, the mismatch always that of the true residual F(V) (a chord step only reuses an
    earlier J); raises ConvergenceError with the history otherwise. ``pattern``: the Jacobian's
    pattern of equations of the same structure, e.g. the previous control iteration's (rebuilt
    where it does not fit)."""
    start = time.perf_counter()
    v = v0.astype(complex)
    v[eq.fixed] = eq.v_fixed
    if pattern is None or not pattern.fits(eq):
        pattern = jacobian_pattern(eq)
    free, y_values, table = pattern.free, _y_values(eq, pattern), pattern.load_table(eq.loads)
    history: list[float] = []
    f = np.zeros(0, dtype=complex)
    solver = _singular(pattern.n_unknowns)
    factorizations, extra = 0, 0
    chorded = False  # whether the last step reused an earlier factorization
    for iteration in range(max_iter + 1):
        point = _load_point(table, v)
        f = (eq.y @ v + _injected(table, point.current, v.size) - eq.i_source_a)[free]
        history.append(mismatch_pu(eq, f, free))
        converged = history[-1] <= tol_pu
        if converged and (not chorded or extra == CHORD_EXTRA or iteration == max_iter):
            return PhaseSolution(
                v, iteration, history[-1], tuple(history), time.perf_counter() - start, pattern, factorizations
            )
        if iteration == max_iter or not np.isfinite(history[-1]):
            break
        chorded = converged or not _refactor(pattern, history)
        if converged:  # below the tolerance by a chord step: CHORD_EXTRA more before it is accepted
            extra += 1
        elif not chorded:
            solver = _factor(pattern, _values(pattern, y_values, _load_values(pattern, point)))
            factorizations += 1
        step = solver(-np.concatenate([f.real, f.imag]))
        v[free] += step[: free.size] + 1j * step[free.size :]
    worst = int(free[np.argmax(np.abs(f) * eq.v_base_v[free])])
    raise ConvergenceError(
        f"the phase-coordinate Newton did not converge in {max_iter} iterations",
        iterations=max_iter,
        mismatch_history=history,
        worst_equation=f"node {worst}",
        worst_mismatch=history[-1],
        elapsed_s=time.perf_counter() - start,
    )
