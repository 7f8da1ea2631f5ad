"""The power flow of islands in phase coordinates: grid-forming units (``units``) on a network
whose admittance follows the frequency, the balanced path's unknowns and laws in sequence
quantities (``mgflow.pf.formulation`` for the balanced form).

Unknowns: every free node's voltage (Re, Im), then nu = omega / omega* where nothing holds
the frequency (droop units only), then u_v of every voltage-restoration controller.
Equations: Kirchhoff's current law at every free node,

    F = Y(nu) V + I_load(V, nu) - I_source - I_unit(V, nu, delta_m, u_v) = 0,

then, with nu unknown, the first unit's positive-sequence angle at 0 (Im V1 = 0, as the
balanced path fixes its node's angle), then |V1| = v_ref at every restored bus. A hierarchical
unit's P reads delta_m, the positive-sequence angle of the frequency-restoration bus, and
the secondary control holds nu = 1.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components

from mgflow import devices
from mgflow.errors import CaseError, ConvergenceError
from mgflow.kinds.unit_base import DELTA_M, NU, UnitKind, q_derivative, q_law
from mgflow.phase import Vsource
from mgflow.unbalanced import newton
from mgflow.unbalanced.build import (
    FrequencyNetwork,
    PhaseNetwork,
    build_network,
    round_off_floor_pu,
    unit_nodes,
)
from mgflow.unbalanced.circuit import PhaseCircuit
from mgflow.unbalanced.newton import GROUND, LoadGroup, PhaseEquations
from mgflow.unbalanced.units import W1, UnitCurrents, sequence_voltage, unit_currents


class FrequencyAdmittance(Protocol):
    """Y(nu) and dY/dnu in siemens, on the equations' nodes."""

    def admittance(self, nu: float) -> sp.csr_array: ...

    def slope(self, nu: float) -> sp.csr_array: ...


@dataclass(frozen=True)
class UnitTable:
    """Grid-forming units, each on three nodes (its a, b, c conductors), laws in p.u. of
    ``s_base_va`` and of its phase-to-ground ``v_base_v``."""

    ids: tuple[str, ...]
    nodes: np.ndarray  # (m, 3)
    v_base_v: np.ndarray
    kind: tuple[UnitKind, ...]
    p_set_pu: np.ndarray
    q_set_pu: np.ndarray
    v_set_pu: np.ndarray
    gain: np.ndarray  # each one's kind's P gain (per p.u. frequency or per radian)
    g_q: np.ndarray
    controller: np.ndarray  # the voltage controller driving it, -1 for none
    y2_s: np.ndarray  # negative-sequence admittance
    y0_s: np.ndarray  # zero-sequence admittance
    s_base_va: float


@dataclass(frozen=True)
class PhaseSecondary:
    """The secondary control: the frequency-restoration bus's three nodes and its angle
    reference, the restored buses' nodes (one a voltage controller) and their |V1| targets."""

    nodes: np.ndarray  # (3,)
    angle0_rad: float
    restore_nodes: np.ndarray  # (k, 3)
    restore_v_base_v: np.ndarray
    v_ref_pu: np.ndarray


@dataclass(frozen=True)
class HeldSources:
    """Sources holding their node's |V1| at ``v_set_pu`` while injecting ``p_w`` (the pv
    kind), positive sequence only; each one's Q is an unknown."""

    ids: tuple[str, ...]
    nodes: np.ndarray  # (k, 3)
    v_base_v: np.ndarray
    p_w: np.ndarray
    v_set_pu: np.ndarray


@dataclass(frozen=True)
class IslandEquations:
    eq: PhaseEquations  # Y at nu = 1, the loads, sources and fixed nodes
    frequency: FrequencyAdmittance
    units: UnitTable
    secondary: PhaseSecondary | None
    held: HeldSources
    frequency_fixed: bool  # a slack or the secondary control holds nu = 1
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class IslandSolution:
    v: np.ndarray
    nu: float
    u_v_pu: np.ndarray
    q_held_var: np.ndarray  # each held source's Q
    iterations: int
    mismatch_pu: float
    history_pu: tuple[float, ...]
    elapsed_s: float
    unit_currents_a: np.ndarray  # (m, 3), injected


@dataclass(frozen=True)
class _Laws:
    """The units' laws at a state: S_law (VA), dS/d|V1| (VA per V), dP/dx per unit (W per
    unit of its P's unknown), dQ/du_v (var per p.u.)."""

    s_va: np.ndarray
    ds_dv1: np.ndarray
    dp_dx: np.ndarray
    dq_du: np.ndarray


def _delta_m(isl: IslandEquations, v: np.ndarray) -> float:
    sec = isl.secondary
    return 0.0 if sec is None else float(np.angle(sequence_voltage(v[sec.nodes][None, :], W1)[0]))


def _laws(isl: IslandEquations, v: np.ndarray, nu: float, u_v: np.ndarray) -> _Laws:
    units = isl.units
    v1_pu = np.abs(sequence_voltage(v[units.nodes], W1)) / units.v_base_v
    angle0 = isl.secondary.angle0_rad if isl.secondary is not None else 0.0
    unknown = {NU: (nu, 1.0), DELTA_M: (_delta_m(isl, v), angle0)}
    p = np.zeros(len(units.ids))
    dp = np.zeros(len(units.ids))
    for kind in set(units.kind):
        rows = np.array([k is kind for k in units.kind])
        x, ref = unknown[kind.variable]
        p[rows] = kind.p_law(x, ref, units.p_set_pu[rows], units.gain[rows])
        dp[rows] = kind.p_derivative(x, ref, units.p_set_pu[rows], units.gain[rows])
    u = np.append(u_v, 0.0)[units.controller]
    q = q_law(v1_pu, units.v_set_pu, u, units.q_set_pu, units.g_q)
    dq_dv, dq_du = q_derivative(units.g_q)
    s = units.s_base_va
    return _Laws(s * (p + 1j * q), 1j * s * dq_dv / units.v_base_v, s * dp, s * np.asarray(dq_du) * np.ones(len(p)))


def _load_frequency_slope(v: np.ndarray, group: LoadGroup) -> np.ndarray:
    """d I / d nu of each load of ``group`` at fixed V."""
    drop = newton.voltage_drop(v, group)
    v_pu = np.abs(drop) / group.v_base_v
    _, _, dp_dnu, dq_dnu = group.kind.derivative(v_pu, group.nu, 1.0, 1.0, *group.parameters)
    ds = group.p_w * dp_dnu + 1j * group.q_var * dq_dnu
    result: np.ndarray = np.conj(ds / drop)
    return result


class _Layout:
    """Where each unknown and equation sits in the real system."""

    def __init__(self, isl: IslandEquations) -> None:
        n = isl.eq.y.shape[0]
        self.free = np.setdiff1d(np.arange(n), isl.eq.fixed)
        self.position = np.full(n + 1, -1, dtype=np.int64)  # node -> free index; GROUND's last
        self.position[self.free] = np.arange(self.free.size)
        self.n_free = self.free.size
        self.has_nu = not isl.frequency_fixed
        self.n_uv = 0 if isl.secondary is None else len(isl.secondary.v_ref_pu)
        self.nu_col = 2 * self.n_free
        self.uv_col = self.nu_col + int(self.has_nu)
        self.q_col = self.uv_col + self.n_uv
        self.size = self.q_col + len(isl.held.ids)


class _Entries:
    """A real sparse matrix gathered entry by entry (duplicates sum)."""

    def __init__(self) -> None:
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.values: list[np.ndarray] = []

    def add(self, rows: np.ndarray, cols: np.ndarray, values: np.ndarray) -> None:
        keep = (rows >= 0) & (cols >= 0)
        self.rows.append(rows[keep])
        self.cols.append(cols[keep])
        self.values.append(values[keep])

    def complex_pair(self, lay: _Layout, row: np.ndarray, col: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
        """dF/dV = a, dF/dconj(V) = b between free node indices ``row`` and ``col``."""
        keep = (row >= 0) & (col >= 0)
        rows, cols = newton.real_entries(row[keep], col[keep], lay.n_free)
        self.add(rows, cols, newton.real_values(a[keep], b[keep]))

    def complex_column(self, lay: _Layout, row: np.ndarray, col: int, d: np.ndarray) -> None:
        """dF/dx = d of a real unknown x at column ``col``."""
        keep = row >= 0
        self.add(np.concatenate([row[keep], row[keep] + lay.n_free]), np.full(2 * int(keep.sum()), col),
                 np.concatenate([d[keep].real, d[keep].imag]))  # fmt: skip

    def real_row(self, lay: _Layout, row: int, col: np.ndarray, dg_dv: np.ndarray) -> None:
        """A real function g of V with dg/dV = ``dg_dv`` at free nodes ``col``."""
        keep = col >= 0
        self.add(np.full(2 * int(keep.sum()), row), np.concatenate([col[keep], col[keep] + lay.n_free]),
                 np.concatenate([2.0 * dg_dv[keep].real, -2.0 * dg_dv[keep].imag]))  # fmt: skip

    def matrix(self, size: int) -> sp.csc_array:
        return sp.csc_array(
            (np.concatenate(self.values), (np.concatenate(self.rows), np.concatenate(self.cols))), shape=(size, size)
        )

    def blocks(self, m: int, size: int) -> tuple[sp.csc_array, np.ndarray, np.ndarray, np.ndarray]:
        """[[A, B], [C, D]] with A the first m rows and columns (sparse), the border dense."""
        rows, cols, values = (np.concatenate(x) for x in (self.rows, self.cols, self.values))
        inner = (rows < m) & (cols < m)
        a = sp.csc_array((values[inner], (rows[inner], cols[inner])), shape=(m, m))
        k = size - m
        b, c, d = np.zeros((m, k)), np.zeros((k, m)), np.zeros((k, k))
        for block, where, r0, c0 in ((b, (rows < m) & (cols >= m), 0, m), (c, (rows >= m) & (cols < m), m, 0),
                                     (d, (rows >= m) & (cols >= m), m, m)):  # fmt: skip
            np.add.at(block, (rows[where] - r0, cols[where] - c0), values[where])
        return a, b, c, d


def _at_frequency(isl: IslandEquations, nu: float) -> PhaseEquations:
    y = isl.frequency.admittance(nu)
    return replace(isl.eq, y=y, loads=tuple(replace(g, nu=nu) for g in isl.eq.loads))


def _units_injected(isl: IslandEquations, v: np.ndarray, laws: _Laws) -> UnitCurrents:
    units = isl.units
    return unit_currents(v[units.nodes], laws.s_va, laws.ds_dv1, units.y2_s, units.y0_s)


def _held_injected(isl: IslandEquations, v: np.ndarray, q_var: np.ndarray) -> UnitCurrents:
    held, zero = isl.held, np.zeros(len(isl.held.ids), dtype=complex)
    return unit_currents(v[held.nodes], held.p_w + 1j * q_var, zero, zero, zero)


def _magnitude_slope(v1: complex, v_base_v: float) -> np.ndarray:
    """d (|V1| / v_base) / dV."""
    result: np.ndarray = np.conj(v1) / (2.0 * abs(v1) * v_base_v) * W1
    return result


def _residual(
    isl: IslandEquations, lay: _Layout, eq: PhaseEquations, v: np.ndarray, uc: UnitCurrents, hc: UnitCurrents
) -> tuple[np.ndarray, np.ndarray]:
    """(KCL at the free nodes, A; the extra equations)."""
    units, held = isl.units, isl.held
    f = newton.residual(eq, v)
    np.add.at(f, units.nodes.ravel(), -uc.current_a.ravel())
    np.add.at(f, held.nodes.ravel(), -hc.current_a.ravel())
    extra = []
    if lay.has_nu:
        extra.append(float(sequence_voltage(v[units.nodes[:1]], W1)[0].imag) / float(units.v_base_v[0]))
    sec = isl.secondary
    if sec is not None and lay.n_uv:
        extra.extend(np.abs(sequence_voltage(v[sec.restore_nodes], W1)) / sec.restore_v_base_v - sec.v_ref_pu)
    extra.extend(np.abs(sequence_voltage(v[held.nodes], W1)) / held.v_base_v - held.v_set_pu)
    return f[lay.free], np.array(extra)


def _jacobian(
    isl: IslandEquations,
    lay: _Layout,
    eq: PhaseEquations,
    dy: sp.csr_array,
    v: np.ndarray,
    laws: _Laws,
    uc: UnitCurrents,
    hc: UnitCurrents,
    pattern: newton.JacobianPattern,
) -> _Entries:
    units, held = isl.units, isl.held
    grid = newton.jacobian(eq, v, pattern).tocoo()
    entries = _Entries()
    entries.add(grid.row.astype(np.int64), grid.col.astype(np.int64), grid.data)
    pos = lay.position
    for nodes, currents in ((units.nodes, uc), (held.nodes, hc)):
        at = pos[nodes]  # (m, 3)
        rows, cols = np.repeat(at, 3, axis=1).ravel(), np.tile(at, (1, 3)).ravel()
        entries.complex_pair(lay, rows, cols, -currents.di_dv.ravel(), -currents.di_dvc.ravel())
    v1 = sequence_voltage(v[held.nodes], W1)
    for k in range(len(held.ids)):
        d = np.zeros(v.size, dtype=complex)
        d[held.nodes[k]] = 1j * hc.di_dp[k]  # dI/dQ = -j dI/dP, in F with a minus
        entries.complex_column(lay, pos[np.arange(v.size)], lay.q_col + k, d)
        entries.real_row(lay, lay.q_col + k, pos[held.nodes[k]], _magnitude_slope(v1[k], held.v_base_v[k]))
    if lay.has_nu:
        d = dy @ v
        for group in eq.loads:
            slope = _load_frequency_slope(v, group)
            np.add.at(d, group.node_from, slope)
            to = group.node_to != GROUND
            np.add.at(d, group.node_to[to], -slope[to])
        reads_nu = np.array([k.variable == NU for k in units.kind])
        np.add.at(d, units.nodes[reads_nu].ravel(), -(uc.di_dp[reads_nu] * laws.dp_dx[reads_nu, None]).ravel())
        entries.complex_column(lay, pos[np.arange(v.size)], lay.nu_col, d)
        entries.real_row(lay, lay.nu_col, pos[units.nodes[0]], _angle_row(units.v_base_v[0]))
    sec = isl.secondary
    if sec is not None:
        _secondary_entries(isl, lay, entries, v, laws, uc)
    return entries


def _angle_row(v_base_v: float) -> np.ndarray:
    """d (Im V1 / v_base) / dV: Im V1 = (V1 - conj V1) / 2j."""
    result: np.ndarray = W1 / (2j * v_base_v)
    return result


def _secondary_entries(
    isl: IslandEquations, lay: _Layout, entries: _Entries, v: np.ndarray, laws: _Laws, uc: UnitCurrents
) -> None:
    units, sec = isl.units, isl.secondary
    assert sec is not None
    pos = lay.position
    # The hierarchical units' P through delta_m = arg V1 of the restoration bus
    hier = np.flatnonzero([k.variable != NU for k in units.kind])
    v1m = sequence_voltage(v[sec.nodes][None, :], W1)[0]
    dd_dv, dd_dvc = W1 / (2j * v1m), -np.conj(W1) / (2j * np.conj(v1m))
    if hier.size:
        di = -(uc.di_dp[hier] * laws.dp_dx[hier, None])  # (h, 3): dF/d delta_m
        rows = np.repeat(pos[units.nodes[hier]], 3, axis=1).ravel()
        cols = np.tile(pos[sec.nodes], (hier.size, 3)).ravel()
        entries.complex_pair(lay, rows, cols, (di[:, :, None] * dd_dv).ravel(), (di[:, :, None] * dd_dvc).ravel())
    # u_v: the driven units' Q
    driven = np.flatnonzero(units.controller >= 0)
    for k in driven:
        d = np.zeros(v.size, dtype=complex)
        d[units.nodes[k]] = -(-1j * uc.di_dp[k] * laws.dq_du[k])
        entries.complex_column(lay, pos[np.arange(v.size)], lay.uv_col + int(units.controller[k]), d)
    # |V1| = v_ref rows
    v1 = sequence_voltage(v[sec.restore_nodes], W1)
    for r in range(len(sec.v_ref_pu)):
        entries.real_row(
            lay, lay.uv_col + r, pos[sec.restore_nodes[r]], _magnitude_slope(v1[r], sec.restore_v_base_v[r])
        )


Step = Callable[[np.ndarray], np.ndarray]


def _bordered_solver(blocks: tuple[sp.csc_array, np.ndarray, np.ndarray, np.ndarray]) -> Step:
    """rhs -> J^-1 rhs with J = [[A, B], [C, D]], A the node equations' (sparse, factorized in a
    fill-reducing order) and the border the few of nu, u_v and the held sources' Q with their
    equations: the border's column of every node (nu's: each node's current follows the
    frequency) would fill A's factors, so it is eliminated by the Schur complement
    D - C A^-1 B instead, formed with the factorization."""
    a, b, c, d = blocks
    m = a.shape[0]
    lu = spla.splu(a, permc_spec="MMD_AT_PLUS_A")
    if not b.shape[1]:
        return lambda rhs: np.asarray(lu.solve(rhs))
    x_b = lu.solve(b)
    schur = d - c @ x_b

    def step(rhs: np.ndarray) -> np.ndarray:
        x_r = lu.solve(rhs[:m])
        border = np.linalg.solve(schur, rhs[m:] - c @ x_r)
        return np.concatenate([x_r - x_b @ border, border])

    return step


def solve_island(isl: IslandEquations, v0: np.ndarray, tol_pu: float, max_iter: int) -> IslandSolution:
    """Newton from ``v0`` (nu = 1, u_v = 0, the held sources' Q 0) until every equation's
    mismatch is below tol_pu (currents in p.u. of each node's base current, voltages in p.u.),
    judged on the true residual; a Jacobian's factorization is kept while each step at least
    halves the mismatch (chord steps, with the grid-connected Newton's rule and its extra step
    below the tolerance, ``newton.CHORD_RATE`` and ``CHORD_EXTRA``)."""
    start = time.perf_counter()
    lay = _Layout(isl)
    v = v0.astype(complex)
    v[isl.eq.fixed] = isl.eq.v_fixed
    nu, u_v, q_var = 1.0, np.zeros(lay.n_uv), np.zeros(len(isl.held.ids))
    pattern = newton.jacobian_pattern(isl.eq)
    history: list[float] = []
    solver: Step | None = None
    chorded, extra_steps = False, 0
    for iteration in range(max_iter + 1):
        eq = _at_frequency(isl, nu)
        laws = _laws(isl, v, nu, u_v)
        uc, hc = _units_injected(isl, v, laws), _held_injected(isl, v, q_var)
        f, extra = _residual(isl, lay, eq, v, uc, hc)
        history.append(max(newton.mismatch_pu(eq, f, lay.free), float(np.max(np.abs(extra), initial=0.0))))
        converged = history[-1] <= tol_pu
        if converged and (not chorded or extra_steps == newton.CHORD_EXTRA or iteration == max_iter):
            return IslandSolution(v, nu, u_v, q_var, iteration, history[-1], tuple(history),
                                  time.perf_counter() - start, uc.current_a)  # fmt: skip
        if iteration == max_iter or not np.isfinite(history[-1]):
            break
        halved = len(history) >= 2 and history[-1] <= newton.CHORD_RATE * history[-2]
        chorded = solver is not None and (converged or halved)
        if converged:
            extra_steps += 1
        if not chorded:
            jacobian = _jacobian(isl, lay, eq, isl.frequency.slope(nu), v, laws, uc, hc, pattern)
            solver = _bordered_solver(jacobian.blocks(2 * lay.n_free, lay.size))
        assert solver is not None
        step = solver(-np.concatenate([f.real, f.imag, extra]))
        v[lay.free] += step[: lay.n_free] + 1j * step[lay.n_free : 2 * lay.n_free]
        if lay.has_nu:
            nu += float(step[lay.nu_col])
        u_v = u_v + step[lay.uv_col : lay.q_col]
        q_var = q_var + step[lay.q_col :]
    raise ConvergenceError(
        f"the phase-coordinate island's Newton did not converge in {max_iter} iterations",
        iterations=max_iter,
        mismatch_history=history,
        worst_equation="",
        worst_mismatch=history[-1],
        elapsed_s=time.perf_counter() - start,
    )


def _no_held_sources() -> HeldSources:
    return HeldSources((), np.zeros((0, 3), dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0))


def _earth_returns(network: PhaseNetwork, units: UnitTable) -> list[str]:
    """A load to earth returns its current through the island's other earth connections: a
    grounded element (a shunt, a grounded winding, an earthed neutral), a unit with a
    zero-sequence admittance, or other loads to earth (then the island's neutral floats: a
    note). A part whose only earth connection is one load gives that load's current no return:
    refused, naming its bus and the remedy."""
    eq = network.equations
    y = abs(eq.y)
    _, component = connected_components(y, directed=False)
    row_sum = np.abs(np.asarray(eq.y.sum(axis=1)).ravel())
    held = set(component[row_sum > 1e-9 * np.asarray(y.sum(axis=1)).ravel()].tolist())
    held |= set(component[units.nodes[np.abs(units.y0_s) > 0].ravel()].tolist())
    to_earth = [k for g in eq.loads for k in g.node_from[g.node_to == GROUND].tolist() if component[k] not in held]
    by_part: dict[int, list[int]] = {}
    for k in to_earth:
        by_part.setdefault(int(component[k]), []).append(k)
    alone = [ks[0] for ks in by_part.values() if len(ks) == 1]
    if alone:
        buses = sorted({network.nodes.names[k] for k in alone})
        raise CaseError(
            f"the load to earth at node(s) {', '.join(buses)} finds no return path in the island: nothing else in "
            "its part of the network is grounded (give a unit a zero-sequence path, ground a neutral, or connect "
            "the load phase to phase)",
            network.circuit.source,
        )
    if by_part:
        return ["the island's neutral floats: no unit or grounded element holds it, so its loads to earth return "
                "their currents through one another and their voltages shift with the unbalance"]  # fmt: skip
    return []


def circuit_island(network: PhaseNetwork, frequency: FrequencyNetwork | None = None) -> IslandEquations:
    """A built circuit's island equations: its grid-forming units (``PhaseCircuit.units``) by
    their kinds' laws, its secondary control, its admittance at every frequency; a Vsource or
    the secondary holds the frequency, else it is an unknown."""
    circuit, nodes = network.circuit, network.nodes
    if circuit.regulators:
        raise CaseError("regulators in a circuit with grid-forming units are not modelled yet", circuit.source,
                        "regulators", circuit.regulators[0].name)  # fmt: skip
    s_base, w_nom = network.equations.s_base_va, 2.0 * np.pi * network.f_hz
    sec = circuit.secondary
    ki = sec.ki_w if sec is not None else 0.0
    us = circuit.units
    v_base_ll = np.array([u.v_base_v for u in us])
    units = UnitTable(
        tuple(u.name for u in us),
        unit_nodes(circuit, nodes),
        v_base_ll / np.sqrt(3.0),
        tuple(u.kind for u in us),
        np.array([u.p_set_w for u in us]) / s_base,
        np.array([u.q_set_var for u in us]) / s_base,
        np.array([u.v_set_pu for u in us]),
        np.array([u.kind.gain(u.kp_rad_s_w, w_nom, ki, s_base) for u in us], dtype=float),
        np.asarray(devices.voltage_gain_pu(np.array([u.kq_v_var for u in us]), v_base_ll, s_base), dtype=float),
        np.array([u.controller for u in us], dtype=np.int64),
        np.array([u.y2_s for u in us], dtype=complex),
        np.array([u.y0_s for u in us], dtype=complex),
        s_base,
    )
    notes = _earth_returns(network, units)
    secondary = None
    if sec is not None:
        restore = np.array([nodes.nodes(bus, k) for bus, k in sec.restored], dtype=np.int64).reshape(-1, 3)
        secondary = PhaseSecondary(
            np.array(nodes.nodes(*sec.frequency_bus), dtype=np.int64),
            sec.angle0_rad,
            restore,
            network.v_base_v[restore[:, 0]] if len(restore) else np.zeros(0),
            np.array(sec.v_ref_pu, dtype=float),
        )
    held_frequency = sec is not None or any(isinstance(b.model, Vsource) for b in circuit.branches)
    at = FrequencyNetwork(network) if frequency is None else frequency
    return IslandEquations(network.equations, at, units, secondary, _no_held_sources(), held_frequency, tuple(notes))


@dataclass(frozen=True)
class SolvedIsland:
    """An island's solution on its network rebuilt at the solved frequency (for its flows)."""

    equations: IslandEquations
    solution: IslandSolution
    network: PhaseNetwork  # at the island's frequency


def solve_circuit_island(circuit: PhaseCircuit, tol_pu: float = 1e-10, max_iter: int = 30) -> SolvedIsland:
    """A circuit with grid-forming units: built, its island equations solved from the no-load
    start (the units held at their set-points) to ``tol_pu`` or what round-off leaves."""
    network = build_network(circuit)
    frequency = FrequencyNetwork(network)
    isl = circuit_island(network, frequency)
    tol = max(tol_pu, round_off_floor_pu(network.equations, network.v_start))
    sol = solve_island(isl, network.v_start, tol, max_iter)
    return SolvedIsland(isl, sol, frequency.network(sol.nu))
