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
from collections.abc import Sequence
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


def voltage_drop(v: np.ndarray, group: LoadGroup) -> np.ndarray:
    to = np.where(group.node_to == GROUND, 0.0, v[np.maximum(group.node_to, 0)])
    result: np.ndarray = v[group.node_from] - to
    return result


def load_currents(v: np.ndarray, group: LoadGroup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The current each load draws (from ``node_from`` to ``node_to``, A) and its Wirtinger
    derivatives dI/dV and dI/dconj(V) with respect to its voltage drop V."""
    drop = voltage_drop(v, group)
    mag = np.abs(drop)
    v_pu = mag / group.v_base_v
    p_pu, q_pu, dp_dv, dq_dv = group.kind.law_and_slope(v_pu, group.nu, 1.0, 1.0, *group.parameters)
    # The laws are linear in (p, q): evaluated at unit powers and scaled, a row with p = 0 and
    # q != 0 draws its own law's Q.
    s_va = group.p_w * p_pu + 1j * group.q_var * q_pu
    ds_dv = (group.p_w * dp_dv + 1j * group.q_var * dq_dv) / group.v_base_v  # d S / d|V|, per volt
    current = np.conj(s_va / drop)
    # d|V|/dV = conj(V) / (2|V|), d|V|/dconj(V) = V / (2|V|); I = conj(S(|V|)) / conj(V).
    di_dmag = np.conj(ds_dv) / np.conj(drop)
    di_dv = di_dmag * np.conj(drop) / (2.0 * mag)
    di_dvc = di_dmag * drop / (2.0 * mag) - np.conj(s_va) / np.conj(drop) ** 2
    return current, di_dv, di_dvc


# d I_f / d V_f = d, d I_f / d V_t = -d, d I_t / d V_f = -d, d I_t / d V_t = d, for a load from f to t.
_LOAD_STAMP = ((0, 0, 1.0), (0, 1, -1.0), (1, 0, -1.0), (1, 1, 1.0))


def _inject(injected: np.ndarray, group: LoadGroup, current: np.ndarray) -> None:
    f, t = group.node_from, group.node_to
    np.add.at(injected, f, current)
    np.add.at(injected, t[t != GROUND], -current[t != GROUND])


def residual(eq: PhaseEquations, v: np.ndarray) -> np.ndarray:
    """F(V): the current leaving each node that nothing supplies, A (at a fixed node: the
    current its ideal source supplies)."""
    injected = np.zeros(v.size, dtype=complex)
    for group in eq.loads:
        _inject(injected, group, load_currents(v, group)[0])
    result: np.ndarray = eq.y @ v + injected - eq.i_source_a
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


class _ColumnOrder:
    """SuperLU's fill-reducing column order of a pattern, found by its first factorization and kept
    for the next ones (ordering is a third of the factorization's time on the 8500-node feeder):
    the columns are gathered into that order and SuperLU told to keep it (NATURAL)."""

    def __init__(self) -> None:
        self.columns: np.ndarray | None = None  # column k of the ordered matrix is column columns[k]
        self.gather = np.zeros(0, dtype=np.int64)  # the values' order in the ordered matrix
        self.indptr = np.zeros(0, dtype=np.int32)
        self.indices = np.zeros(0, dtype=np.int32)

    def solve(self, indptr: np.ndarray, indices: np.ndarray, values: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        size = rhs.size
        if self.columns is None:
            lu = spla.splu(sp.csc_array((values, indices, indptr), shape=(size, size)), permc_spec="MMD_AT_PLUS_A")
            self._keep(np.argsort(lu.perm_c), indptr, indices)
            return np.asarray(lu.solve(rhs))
        ordered = sp.csc_array((values[self.gather], self.indices, self.indptr), shape=(size, size))
        x = np.empty(size)
        x[self.columns] = spla.splu(ordered, permc_spec="NATURAL").solve(rhs)
        return x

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
    load_unit: tuple[np.ndarray, ...]  # per load group: the unit of each derivative kept (both ends free)
    load_sign: tuple[np.ndarray, ...]  # per load group: its sign
    load_slot: np.ndarray  # the slots of every group's real values, groups in turn
    dense_slot: np.ndarray | None  # a small system's: each slot's place in the dense row-major matrix
    structure: tuple[np.ndarray, ...]  # what it was built from: Y's indptr, indices, the fixed and load nodes
    order: _ColumnOrder = field(default_factory=_ColumnOrder)

    @property
    def n_unknowns(self) -> int:
        return 2 * self.free.size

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
    units, signs = [], []
    for group in eq.loads:
        ends = (position[group.node_from], position[group.node_to])
        kept = [(np.flatnonzero((ends[rr] >= 0) & (ends[cc] >= 0)), rr, cc, sign) for rr, cc, sign in _LOAD_STAMP]
        units.append(np.concatenate([unit for unit, *_ in kept]))
        signs.append(np.concatenate([np.full(unit.size, sign) for unit, _, _, sign in kept]))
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
        tuple(units),
        tuple(signs),
        slot[n_y:],
        rows_of_keys * size + cols_of_keys if size <= DENSE_MAX_UNKNOWNS else None,
        tuple(a.copy() for a in _structure(eq)),
    )


def _load_terms(eq: PhaseEquations, pattern: JacobianPattern, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """I_load(V) on the nodes, and the loads' real Jacobian values in ``pattern.load_slot``'s order."""
    injected = np.zeros(v.size, dtype=complex)
    values = [np.zeros(0)]
    for group, unit, sign in zip(eq.loads, pattern.load_unit, pattern.load_sign, strict=True):
        current, di_dv, di_dvc = load_currents(v, group)
        _inject(injected, group, current)
        values.append(real_values(sign * di_dv[unit], sign * di_dvc[unit]))
    return injected, np.concatenate(values)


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
    values = _values(pattern, _y_values(eq, pattern), _load_terms(eq, pattern, v)[1])
    return sp.csc_array((values, pattern.indices, pattern.indptr), shape=(pattern.n_unknowns,) * 2)


def _step(pattern: JacobianPattern, values: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """J^-1 rhs: a dense LU for a small system, else SuperLU's; NaN where J is singular (the
    Newton then stops as not converged, as it did on spsolve's NaN)."""
    size = pattern.n_unknowns
    try:
        if pattern.dense_slot is not None:
            dense = np.zeros(size * size)
            dense[pattern.dense_slot] = values
            return np.asarray(np.linalg.solve(dense.reshape(size, size), rhs))
        return pattern.order.solve(pattern.indptr, pattern.indices, values, rhs)
    except (np.linalg.LinAlgError, RuntimeError):  # singular: LAPACK's and SuperLU's words for it
        return np.full(size, np.nan)


def solve(
    eq: PhaseEquations, v0: np.ndarray, tol_pu: float, max_iter: int, pattern: JacobianPattern | None = None
) -> PhaseSolution:
    """Newton from ``v0`` until every node's current mismatch is below tol_pu of its base
    current; raises ConvergenceError with the history otherwise. ``pattern``: the Jacobian's
    pattern of equations of the same structure, e.g. the previous control iteration's (rebuilt
    where it does not fit)."""
    start = time.perf_counter()
    v = v0.astype(complex)
    v[eq.fixed] = eq.v_fixed
    if pattern is None or not pattern.fits(eq):
        pattern = jacobian_pattern(eq)
    free, y_values = pattern.free, _y_values(eq, pattern)
    history: list[float] = []
    f = np.zeros(0, dtype=complex)
    for iteration in range(max_iter + 1):
        injected, load_values = _load_terms(eq, pattern, v)
        f = (eq.y @ v + injected - eq.i_source_a)[free]
        history.append(mismatch_pu(eq, f, free))
        if history[-1] <= tol_pu:
            return PhaseSolution(v, iteration, history[-1], tuple(history), time.perf_counter() - start, pattern)
        if iteration == max_iter or not np.isfinite(history[-1]):
            break
        step = _step(pattern, _values(pattern, y_values, load_values), -np.concatenate([f.real, f.imag]))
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
