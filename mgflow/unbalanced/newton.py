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


def _drop(v: np.ndarray, group: LoadGroup) -> np.ndarray:
    to = np.where(group.node_to == GROUND, 0.0, v[np.maximum(group.node_to, 0)])
    result: np.ndarray = v[group.node_from] - to
    return result


def load_currents(v: np.ndarray, group: LoadGroup) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The current each load draws (from ``node_from`` to ``node_to``, A) and its Wirtinger
    derivatives dI/dV and dI/dconj(V) with respect to its voltage drop V."""
    drop = _drop(v, group)
    mag = np.abs(drop)
    v_pu = mag / group.v_base_v
    p_pu, q_pu = group.kind.law(v_pu, group.nu, 1.0, 1.0, *group.parameters)
    dp_dv, dq_dv, _, _ = group.kind.derivative(v_pu, group.nu, 1.0, 1.0, *group.parameters)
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


def _stamp(n: int, rows: list[np.ndarray], cols: list[np.ndarray], values: list[np.ndarray]) -> sp.csr_array:
    if not rows:
        return sp.csr_array((n, n), dtype=complex)
    r, c, x = np.concatenate(rows), np.concatenate(cols), np.concatenate(values)
    keep = (r != GROUND) & (c != GROUND)
    return sp.csr_array((x[keep], (r[keep], c[keep])), shape=(n, n))


def _loads(eq: PhaseEquations, v: np.ndarray) -> tuple[np.ndarray, sp.csr_array, sp.csr_array]:
    """I_load(V) and its two Wirtinger Jacobians, stamped on the nodes."""
    n = v.size
    injected = np.zeros(n, dtype=complex)
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    a_values: list[np.ndarray] = []
    b_values: list[np.ndarray] = []
    for group in eq.loads:
        current, di_dv, di_dvc = load_currents(v, group)
        f, t = group.node_from, group.node_to
        np.add.at(injected, f, current)
        np.add.at(injected, t[t != GROUND], -current[t != GROUND])
        # d I_f / d V_f = d, d I_f / d V_t = -d, d I_t / d V_f = -d, d I_t / d V_t = d.
        for rr, cc, sign in ((f, f, 1.0), (f, t, -1.0), (t, f, -1.0), (t, t, 1.0)):
            rows.append(rr)
            cols.append(cc)
            a_values.append(sign * di_dv)
            b_values.append(sign * di_dvc)
    return injected, _stamp(n, rows, cols, a_values), _stamp(n, rows, cols, b_values)


def residual(eq: PhaseEquations, v: np.ndarray) -> np.ndarray:
    """F(V): the current leaving each node that nothing supplies, A (at a fixed node: the
    current its ideal source supplies)."""
    injected, _, _ = _loads(eq, v)
    result: np.ndarray = eq.y @ v + injected - eq.i_source_a
    return result


def _real_jacobian(a: sp.csr_array, b: sp.csr_array) -> sp.csc_array:
    """d(Re F, Im F)/d(Re V, Im V) from A = dF/dV and B = dF/dconj(V)."""
    plus, minus = a + b, a - b
    return sp.block_array([[plus.real, -minus.imag], [plus.imag, minus.real]], format="csc")


def _mismatch_pu(eq: PhaseEquations, f: np.ndarray, free: np.ndarray) -> float:
    """The largest current mismatch of the free nodes in p.u. of each one's base current,
    s_base / v_base (not |V conj(F)|, which vanishes at V = 0 however wrong the currents are)."""
    return float(np.max(np.abs(f) * eq.v_base_v[free], initial=0.0) / eq.s_base_va)


def solve(eq: PhaseEquations, v0: np.ndarray, tol_pu: float, max_iter: int) -> PhaseSolution:
    """Newton from ``v0`` until every node's current mismatch is below tol_pu of its base
    current; raises ConvergenceError with the history otherwise."""
    start = time.perf_counter()
    v = v0.astype(complex)
    v[eq.fixed] = eq.v_fixed
    free = np.setdiff1d(np.arange(v.size), eq.fixed)
    rows = np.concatenate([free, free + v.size])  # the free nodes' (Re, Im) in the real system
    history: list[float] = []
    f = np.zeros(0, dtype=complex)
    for iteration in range(max_iter + 1):
        injected, a, b = _loads(eq, v)
        f = (eq.y @ v + injected - eq.i_source_a)[free]
        history.append(_mismatch_pu(eq, f, free))
        if history[-1] <= tol_pu:
            return PhaseSolution(v, iteration, history[-1], tuple(history), time.perf_counter() - start)
        if iteration == max_iter or not np.isfinite(history[-1]):
            break
        jac = _real_jacobian(eq.y + a, b)[rows][:, rows]
        step = spla.spsolve(jac.tocsc(), -np.concatenate([f.real, f.imag]))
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
