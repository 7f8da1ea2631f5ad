"""A ``PhaseCircuit`` as node equations: its nodes numbered, each branch stamped by its model's
law at the circuit's frequency, its loads gathered by kind; and its solution by Newton.

The start is the no-load solution with each load's admittance at its rated voltage in the
network (OpenDSS's own first guess); each node's base is its bus's voltage base as OpenDSS's
Calcvoltagebases picks it (the listed base nearest the bus's no-load line-to-line voltage), taken
once, at the circuit's first taps, as OpenDSS takes it. ``with_taps`` re-stamps only the
transformers whose taps moved, in place in Y (its structure kept), and keeps the bases; a control
loop's later solves start from its last solution where the Newton keeps factorizations (sparse).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components

from mgflow.errors import CaseError
from mgflow.phase import (
    Capacitor,
    LineGeometry,
    LineMatrices,
    Reactor,
    ReactorMatrix,
    Transformer,
    Vsource,
    capacitor_yprim,
    capacitor_yprim_dfreq,
    geometry_line_yprim,
    geometry_line_yprim_dfreq,
    line_yprim,
    line_yprim_dfreq,
    reactor_matrix_yprim,
    reactor_matrix_yprim_dfreq,
    reactor_yprim,
    reactor_yprim_dfreq,
    transformer_yprim,
    transformer_yprim_dfreq,
    vsource_emf,
    vsource_yprim,
    vsource_yprim_dfreq,
)
from mgflow.phase.lines import line_yprims, line_yprims_dfreq
from mgflow.phase.shunts import (
    CapacitorBank,
    CapacitorMatrix,
    capacitor_bank_yprim,
    capacitor_bank_yprim_dfreq,
    capacitor_matrix_yprim,
    capacitor_matrix_yprim_dfreq,
)
from mgflow.phase.transforms import CMatrix
from mgflow.unbalanced import newton
from mgflow.unbalanced.circuit import Branch, Injection, PhaseCircuit, Taps, Terminal
from mgflow.unbalanced.network import Nodes, Stamp, assembly, equations
from mgflow.unbalanced.newton import GROUND, JacobianPattern, LoadGroup, PhaseEquations, PhaseSolution, solve

S_BASE_VA = 1.0e6  # the mismatch's power base (a scale for the tolerance only)

_YPRIM: Mapping[type, Callable[[Any, float], CMatrix]] = {
    Vsource: vsource_yprim,
    LineMatrices: line_yprim,
    LineGeometry: geometry_line_yprim,
    Transformer: transformer_yprim,
    Capacitor: capacitor_yprim,
    Reactor: reactor_yprim,
    ReactorMatrix: reactor_matrix_yprim,
    CapacitorBank: capacitor_bank_yprim,
    CapacitorMatrix: capacitor_matrix_yprim,
}
# Each model's d Yprim / d f (S/Hz), beside its law: an island's frequency is an unknown.
_DYPRIM: Mapping[type, Callable[[Any, float], CMatrix]] = {
    Vsource: vsource_yprim_dfreq,
    LineMatrices: line_yprim_dfreq,
    LineGeometry: geometry_line_yprim_dfreq,
    Transformer: transformer_yprim_dfreq,
    Capacitor: capacitor_yprim_dfreq,
    Reactor: reactor_yprim_dfreq,
    ReactorMatrix: reactor_matrix_yprim_dfreq,
    CapacitorBank: capacitor_bank_yprim_dfreq,
    CapacitorMatrix: capacitor_matrix_yprim_dfreq,
}


def _emf(branch: Branch) -> np.ndarray | None:
    """A Vsource's EMFs on its first terminal's conductors, zero on its second's."""
    if not isinstance(branch.model, Vsource):
        return None
    return np.concatenate([vsource_emf(branch.model), np.zeros(branch.model.n_phases, dtype=complex)])


Met = dict[Terminal, list[int]]  # the nodes of the terminals met so far in a build


def _on(branch: Branch, nodes: Nodes, met: Met | None = None) -> tuple[int, ...]:
    """The node of each of the branch's conductors, numbered where first named; ``met``: the
    terminals already met (a feeder's lines share their buses' terminals: the European LV
    feeder's 906 lines name 5554 conductors)."""
    on: list[int] = []
    for t in branch.terminals:
        if met is None:
            on += nodes.nodes(t.bus, t.conductors)
            continue
        found = met.get(t)
        if found is None:
            found = met[t] = nodes.nodes(t.bus, t.conductors)
        on += found
    return tuple(on)


def branch_stamp(branch: Branch, nodes: Nodes, f_hz: float) -> Stamp:
    """The branch's Yprim at ``f_hz`` on its terminals' nodes."""
    return Stamp(_YPRIM[type(branch.model)](branch.model, f_hz), _on(branch, nodes), _emf(branch))


LineGroup = tuple[list[int], np.ndarray]  # the branch indices of lines sharing their matrices per km, their lengths


def _per_km_groups(branches: tuple[Branch, ...]) -> list[LineGroup]:
    """The lines given by one set of matrices per km (a linecode's, shared), by branch index,
    with their lengths (km)."""
    groups: dict[tuple[int, int, int, float, object], list[int]] = {}
    for k, b in enumerate(branches):
        m = b.model
        if isinstance(m, LineMatrices):
            key = (id(m.r_ohm_per_km), id(m.x_ohm_per_km), id(m.c_nf_per_km), m.base_frequency_hz, m.earth)
            groups.setdefault(key, []).append(k)
    return [
        (group, np.array([branches[k].model.length_km for k in group]))  # type: ignore[union-attr]
        for group in groups.values()
    ]


def _yprims(
    branches: tuple[Branch, ...], f_hz: float, slope: bool = False, groups: list[LineGroup] | None = None
) -> list[CMatrix]:
    """Every branch's Yprim at f (``slope``: its d/df), in order; the lines of one linecode
    (``groups``, found where not given) batched (``line_yprims``: equal to one at a time to the bit)."""
    batched, single = (line_yprims_dfreq, _DYPRIM) if slope else (line_yprims, _YPRIM)
    yprims: dict[int, CMatrix] = {}
    for group, lengths in _per_km_groups(branches) if groups is None else groups:
        first = branches[group[0]].model
        assert isinstance(first, LineMatrices)
        yprims.update(zip(group, batched(first, lengths, f_hz), strict=True))
    return [yprims[k] if k in yprims else single[type(b.model)](b.model, f_hz) for k, b in enumerate(branches)]


def _stamps(branches: tuple[Branch, ...], nodes: Nodes, f_hz: float) -> tuple[Stamp, ...]:
    """Every branch's stamp, in order (their nodes numbered in that order)."""
    met: Met = {}
    return tuple(Stamp(y, _on(b, nodes, met), _emf(b)) for y, b in zip(_yprims(branches, f_hz), branches, strict=True))


@dataclass(frozen=True)
class PhaseNetwork:
    """A circuit's node equations, its nodes, one stamp per branch (in the circuit's order), the
    start and each node's base voltage (V)."""

    circuit: PhaseCircuit
    nodes: Nodes
    stamps: tuple[Stamp, ...]
    equations: PhaseEquations
    v_start: np.ndarray
    v_base_v: np.ndarray
    f_hz: float
    y_rated: sp.csr_array  # the loads' admittances at their rated voltages (the start's), taps apart
    # per restamped branch, where its Yprim's entries land in Y.data (Y's structure stays: see with_taps)
    y_slots: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, compare=False, repr=False)

    @property
    def notes(self) -> tuple[str, ...]:
        return self.circuit.notes


@dataclass(frozen=True)
class NetworkSolution:
    network: PhaseNetwork
    solution: PhaseSolution

    def voltages(self) -> dict[str, complex]:
        """Each node's voltage to ground (V) by its name ``<bus>.<k>``."""
        return dict(zip(self.network.nodes.names, self.solution.v.tolist(), strict=True))


def _load_groups(injections: tuple[Injection, ...], nodes: Nodes) -> list[LoadGroup]:
    """The injections' pieces gathered by kind, one LoadGroup each."""
    by_kind: dict[str, list[tuple[Injection, int, int, float, float]]] = {}
    for inj in injections:
        for p in inj.pieces:
            ends = (nodes.node(*p.node_from), nodes.node(*p.node_to))
            by_kind.setdefault(inj.kind.name, []).append((inj, *ends, p.p_w, p.q_var))
    groups = []
    for rows in by_kind.values():
        kind = rows[0][0].kind
        groups.append(
            LoadGroup(
                kind,
                np.array([r[1] for r in rows], dtype=np.int64),
                np.array([r[2] for r in rows], dtype=np.int64),
                np.array([r[0].v_base_v for r in rows]),
                np.array([r[3] for r in rows]),
                np.array([r[4] for r in rows]),
                tuple(np.array([r[0].parameters[k] for r in rows]) for k in range(len(kind.parameters))),
            )
        )
    return groups


def _rated_admittance(groups: Sequence[LoadGroup], n_node: int) -> sp.csr_array:
    """Each load unit's admittance at its rated voltage, (p - jq) / V_base^2, between its nodes."""
    if not groups:
        return sp.csr_array((n_node, n_node), dtype=complex)
    f = np.concatenate([g.node_from for g in groups])
    t = np.concatenate([g.node_to for g in groups])
    y = np.concatenate([(g.p_w - 1j * g.q_var) / g.v_base_v**2 for g in groups])
    rows, cols = np.concatenate([f, t, f, t]), np.concatenate([f, t, t, f])
    values = np.concatenate([y, y, -y, -y])
    keep = (rows != GROUND) & (cols != GROUND)
    return sp.csr_array((values[keep], (rows[keep], cols[keep])), shape=(n_node, n_node))


def _no_load_start(
    eq: PhaseEquations, y_rated: sp.csr_array, held: np.ndarray | None = None, v_held: np.ndarray | None = None
) -> np.ndarray:
    """The voltages with each load its admittance at its rated voltage: OpenDSS's first guess
    (by a dense LU where the Newton's is dense too: SuperLU's set-up costs more there; NaN where
    Y is singular, as spsolve gives, and the Newton then reports not converged); with the nodes
    ``held`` at ``v_held`` (an island's units at their set-points)."""
    if held is not None and v_held is not None:
        return _held_start(eq, y_rated, held, v_held)
    n = eq.y.shape[0]
    if 2 * n > newton.DENSE_MAX_UNKNOWNS:
        return np.asarray(spla.spsolve((eq.y + y_rated).tocsc(), eq.i_source_a), dtype=complex)
    try:
        return np.asarray(np.linalg.solve(eq.y.toarray() + y_rated.toarray(), eq.i_source_a), dtype=complex)
    except np.linalg.LinAlgError:
        return np.full(n, np.nan, dtype=complex)


def _held_start(eq: PhaseEquations, y_rated: sp.csr_array, held: np.ndarray, v_held: np.ndarray) -> np.ndarray:
    y = (eq.y + y_rated).tocsc()
    free = np.setdiff1d(np.arange(y.shape[0]), held)
    v = np.zeros(y.shape[0], dtype=complex)
    v[held] = v_held
    rhs = eq.i_source_a[free] - y[free][:, held] @ v_held
    v[free] = spla.spsolve(y[free][:, free].tocsc(), rhs)
    return v


ROTATION = np.exp(-2j * np.pi / 3 * np.arange(3))  # a, b, c of a positive-sequence set


def unit_nodes(circuit: PhaseCircuit, nodes: Nodes) -> np.ndarray:
    """(m, 3): each grid-forming unit's a, b, c nodes."""
    return np.array(
        [nodes.nodes(u.terminal.bus, u.terminal.conductors) for u in circuit.units], dtype=np.int64
    ).reshape(-1, 3)


def _unit_set_points(circuit: PhaseCircuit) -> np.ndarray:
    """(m, 3): each unit's v_set as a positive-sequence set (V to ground), turned to the
    secondary's reference angle."""
    angle0 = circuit.secondary.angle0_rad if circuit.secondary is not None else 0.0
    magnitude = np.array([u.v_set_pu * u.v_base_v / math.sqrt(3.0) for u in circuit.units])
    return np.asarray(magnitude[:, None] * ROTATION[None, :] * np.exp(1j * angle0))


def _rows(y: sp.csr_array) -> np.ndarray:
    """The row of each of Y's stored entries (CSR order)."""
    return np.repeat(np.arange(y.shape[0]), np.diff(y.indptr))


def _row_sums(y: sp.csr_array, values: np.ndarray) -> np.ndarray:
    """Per row, the sum of ``values`` (one per stored entry of y), in CSR order: y's own @ and
    sum(axis=1) without a sparse matrix built for them."""
    return np.bincount(_rows(y), values, y.shape[0])


def _bus_bases_v(voltage_bases_kv: tuple[float, ...], nodes: Nodes, v: np.ndarray) -> np.ndarray:
    """Each node's base (V, to ground): its bus's listed base (kV line to line) nearest the
    no-load line-to-line voltage of the bus's first node; without listed bases, that voltage."""
    first: dict[str, int] = {}
    for k, bus in enumerate(nodes.bus_of):
        first.setdefault(bus, k)
    order = {bus: i for i, bus in enumerate(first)}
    of_node = np.fromiter((order[bus] for bus in nodes.bus_of), dtype=np.int64, count=len(nodes.bus_of))
    kv = np.abs(v[np.fromiter(first.values(), dtype=np.int64, count=len(first))]) * math.sqrt(3.0) / 1000.0
    bases = np.asarray(voltage_bases_kv, dtype=float)
    if bases.size:
        kv = bases[np.argmin(np.abs(bases[None, :] - kv[:, None]), axis=1)]
    return np.asarray(kv[of_node] * 1000.0 / math.sqrt(3.0))


def _elements_on(circuit: PhaseCircuit, nodes: set[str]) -> list[str]:
    """The elements with a conductor on one of ``nodes``, each with where it is defined."""
    found = [
        (b.name, b.defined)
        for b in circuit.branches
        if any(f"{t.bus}.{k}" in nodes for t in b.terminals for k in t.conductors)
    ]
    found += [
        (i.name, i.defined)
        for i in circuit.injections
        if any(f"{bus}.{k}" in nodes for p in i.pieces for bus, k in (p.node_from, p.node_to))
    ]
    return [f"{name} ({defined})" if defined else name for name, defined in found]


def _shown(names: list[str], most: int = 10) -> str:
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")


def _refuse_unreached(
    eq: PhaseEquations, y_rated: sp.csr_array, nodes: Nodes, circuit: PhaseCircuit, units: np.ndarray
) -> None:
    """Parts of the network that no element (branch or load) joins to a source have no voltage
    for their loads, or none at all where nothing joins them to earth either (their admittance
    is singular): named with the elements on them, instead of a Newton that meets NaN. A part
    with no source and no load but a shunt to earth (a capacitor behind an open switch's
    unconnected conductor) is de-energised: it solves to zero, as OpenDSS's does."""
    n = eq.y.shape[0]
    y_abs, load_abs = np.abs(eq.y.data), np.abs(y_rated.data)
    weight = np.concatenate([y_abs, load_abs])
    joined = weight > 0.0  # an element's or a load's admittance joins its nodes; an exact zero does not
    rows, cols = (
        np.concatenate([_rows(eq.y), _rows(y_rated)])[joined],
        np.concatenate([eq.y.indices, y_rated.indices])[joined],
    )
    # each edge both ways: on a symmetric graph the strong components are the undirected ones, and
    # scipy finds them without the transpose its undirected search builds (a sixth of the build's time)
    graph = sp.csr_array(
        (np.tile(weight[joined], 2), (np.concatenate([rows, cols]), np.concatenate([cols, rows]))), shape=(n, n)
    )
    n_parts, component = connected_components(graph, directed=True, connection="strong")

    def part_has(node: np.ndarray) -> np.ndarray:
        """Whether each node's part holds a node where ``node`` is true."""
        has = np.zeros(n_parts, dtype=bool)
        has[component[node]] = True
        return np.asarray(has[component])

    sourced = np.abs(eq.i_source_a) > 0
    sourced[units.ravel()] = True  # a grid-forming unit feeds its part too
    fed = part_has(sourced)
    loaded = part_has(_row_sums(y_rated, load_abs) > 0)
    row_sum = np.abs(_row_sums(eq.y, eq.y.data.real) + 1j * _row_sums(eq.y, eq.y.data.imag))
    earthed = part_has(row_sum > 1e-9 * _row_sums(eq.y, y_abs))
    unreached = [nodes.names[k] for k in np.flatnonzero(~fed & (loaded | ~earthed))]
    if unreached:
        buses = sorted({name.rsplit(".", 1)[0] for name in unreached})
        what = (
            f"no element joins bus(es) {_shown(buses)} (nodes {_shown(unreached)}; on them: "
            f"{_shown(_elements_on(circuit, set(unreached)))}) to a source or a grid-forming unit: isolated parts of a "
            "circuit are not solved"
        )
        raise CaseError(what, circuit.source)


def build_network(circuit: PhaseCircuit, f_hz: float | None = None) -> PhaseNetwork:
    """The circuit's node equations at ``f_hz`` (its base frequency by default), the no-load
    start and the node bases."""
    f = circuit.base_frequency_hz if f_hz is None else f_hz
    nodes = Nodes()
    stamps = _stamps(circuit.branches, nodes, f)
    groups = _load_groups(circuit.injections, nodes)
    units = unit_nodes(circuit, nodes)
    n = len(nodes.names)
    eq = equations(stamps, groups, n, np.ones(n), S_BASE_VA)
    y_rated = _rated_admittance(groups, n)
    _refuse_unreached(eq, y_rated, nodes, circuit, units)
    held = (units.ravel(), _unit_set_points(circuit).ravel()) if circuit.units else (None, None)
    v_start = _no_load_start(eq, y_rated, *held)
    v_base = _bus_bases_v(circuit.voltage_bases_kv, nodes, v_start)
    return PhaseNetwork(circuit, nodes, stamps, replace(eq, v_base_v=v_base), v_start, v_base, f, y_rated)


def _y_slots(y: sp.csr_array, stamp: Stamp) -> tuple[np.ndarray, np.ndarray]:
    """Which entries of a stamp's raveled Yprim land in Y (earth's dropped), and where in Y.data."""
    n = y.shape[0]
    nodes = np.asarray(stamp.nodes, dtype=np.int64)
    rows, cols = np.repeat(nodes, nodes.size), np.tile(nodes, nodes.size)
    kept = np.flatnonzero((rows != GROUND) & (cols != GROUND))
    keys = _rows(y) * n + y.indices  # ascending: canonical CSR
    where = rows[kept] * n + cols[kept]
    slot = np.searchsorted(keys, where)
    assert np.array_equal(keys[np.minimum(slot, keys.size - 1)], where), "a restamped entry outside Y's structure"
    return kept, slot


def _restamped(network: PhaseNetwork, changes: Sequence[tuple[int, Stamp]]) -> sp.csr_array:
    """Y with each changed branch's (index, new stamp) difference from its old stamp added to the
    entries it has: Y's structure (its explicit zeros included) stays, so the Jacobian's pattern
    and column order still fit, and each branch's slots in Y.data, found once, serve every change."""
    y = network.equations.y
    data = y.data.copy()
    for k, new in changes:
        if k not in network.y_slots:
            network.y_slots[k] = _y_slots(y, new)
        kept, slot = network.y_slots[k]
        np.add.at(data, slot, (new.yprim_s - network.stamps[k].yprim_s).ravel()[kept])
    return sp.csr_array((data, y.indices, y.indptr), shape=y.shape)


def with_taps(network: PhaseNetwork, taps: Taps, v_start: np.ndarray | None = None) -> PhaseNetwork:
    """The network with the named transformers at ``taps``: only their stamps are rebuilt, and
    Y changes by their difference in place (its structure kept); nodes and bases stay. The start
    is ``v_start`` (a control loop's last solution, where the Newton keeps factorizations) or the
    no-load start taken anew (a dense Newton's best: from it IEEE 13's three control iterations
    take 2, 2, 2 iterations against 2, 3, 3 from the last taps' solution)."""
    circuit = network.circuit.with_taps(taps)
    stamps = list(network.stamps)
    changes: list[tuple[int, Stamp]] = []
    for name in taps:
        k, _ = circuit.transformer(name)
        if circuit.branches[k] is network.circuit.branches[k]:
            continue
        stamps[k] = branch_stamp(circuit.branches[k], network.nodes, network.f_hz)
        changes.append((k, stamps[k]))
    eq = replace(network.equations, y=_restamped(network, changes))
    start = _no_load_start(eq, network.y_rated) if v_start is None else v_start
    return replace(network, circuit=circuit, stamps=tuple(stamps), equations=eq, v_start=start)


class FrequencyNetwork:
    """A network's branches at any frequency nu f (an island's frequency follows its droop
    units): Y and dY/dnu (S), every branch by its model's law at that frequency, refilled on
    the network's structure; and the network itself there, for its flows. At nu = 1 they are
    the network's own; the last frequency's are kept."""

    def __init__(self, network: PhaseNetwork) -> None:
        self.base = network
        self._on = assembly([stamp.nodes for stamp in network.stamps], len(network.nodes.names))
        self._groups = _per_km_groups(network.circuit.branches)
        self._nu = 1.0
        self._yprims: list[CMatrix] = [stamp.yprim_s for stamp in network.stamps]
        self._y: sp.csr_array = network.equations.y
        self._slope: sp.csr_array | None = None

    def _move(self, nu: float) -> None:
        if nu != self._nu:
            self._nu, self._slope = nu, None
            self._yprims = _yprims(self.base.circuit.branches, self.base.f_hz * nu, groups=self._groups)
            self._y = self._on.matrix(self._yprims)

    def admittance(self, nu: float) -> sp.csr_array:
        self._move(nu)
        return self._y

    def slope(self, nu: float) -> sp.csr_array:
        """dY/dnu at nu."""
        self._move(nu)
        if self._slope is None:
            f0 = self.base.f_hz
            slopes = _yprims(self.base.circuit.branches, f0 * nu, slope=True, groups=self._groups)
            self._slope = self._on.matrix(slopes) * f0
        return self._slope

    def network(self, nu: float) -> PhaseNetwork:
        """The network at nu: its branches stamped there, its loads' laws read there; nodes,
        bases and start kept."""
        self._move(nu)
        net = self.base
        stamps = tuple(Stamp(y, s.nodes, s.emf_v) for y, s in zip(self._yprims, net.stamps, strict=True))
        eq = replace(net.equations, y=self._y, loads=tuple(replace(g, nu=nu) for g in net.equations.loads))
        return replace(net, stamps=stamps, equations=eq, f_hz=net.f_hz * nu)


def round_off_floor_pu(eq: PhaseEquations, v: np.ndarray) -> float:
    """The current mismatch (p.u., as ``newton.solve`` measures it) that round-off alone leaves:
    8 ulps of the largest sum |Y_kj| |V_j| at a node. A stiff source or a transformer of tiny
    impedance makes it far larger than 1e-12 (1e-8 on the IEEE 13-node feeder's substation)."""
    scale = _row_sums(eq.y, np.abs(eq.y.data) * np.abs(v)[eq.y.indices])
    return float(8.0 * np.finfo(float).eps * np.max(scale * eq.v_base_v) / eq.s_base_va)


def solve_network(
    network: PhaseNetwork, tol_pu: float = 1e-10, max_iter: int = 30, pattern: JacobianPattern | None = None
) -> NetworkSolution:
    """The network's power flow by Newton from its no-load start, to ``tol_pu`` or the mismatch
    round-off leaves, whichever is larger; ConvergenceError otherwise. ``pattern``: the Jacobian's
    of an earlier solve of the same structure (another taps' network), kept where it fits."""
    tol = max(tol_pu, round_off_floor_pu(network.equations, network.v_start))
    return NetworkSolution(network, solve(network.equations, network.v_start, tol, max_iter, pattern))


__all__ = [
    "GROUND",
    "FrequencyNetwork",
    "NetworkSolution",
    "PhaseNetwork",
    "branch_stamp",
    "build_network",
    "round_off_floor_pu",
    "solve_network",
    "with_taps",
]
