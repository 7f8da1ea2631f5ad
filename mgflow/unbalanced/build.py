"""A ``PhaseCircuit`` as node equations: its nodes numbered, each branch stamped by its model's
law at the circuit's frequency, its loads gathered by kind; and its solution by Newton.

The start is the no-load solution with each load's admittance at its rated voltage in the
network (OpenDSS's own first guess); each node's base is its bus's voltage base as OpenDSS's
Calcvoltagebases picks it (the listed base nearest the bus's no-load line-to-line voltage), taken
once, at the circuit's first taps, as OpenDSS takes it. ``with_taps`` re-stamps only the
transformers whose taps moved and keeps the bases.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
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
    geometry_line_yprim,
    line_yprim,
    reactor_matrix_yprim,
    reactor_yprim,
    transformer_yprim,
    vsource_emf,
    vsource_yprim,
)
from mgflow.phase.shunts import (
    CapacitorBank,
    CapacitorMatrix,
    capacitor_bank_yprim,
    capacitor_matrix_yprim,
)
from mgflow.phase.transforms import CMatrix
from mgflow.unbalanced.circuit import Branch, Injection, PhaseCircuit, Taps
from mgflow.unbalanced.network import Nodes, Stamp, admittance, equations
from mgflow.unbalanced.newton import GROUND, LoadGroup, PhaseEquations, PhaseSolution, solve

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


def branch_stamp(branch: Branch, nodes: Nodes, f_hz: float) -> Stamp:
    """The branch's Yprim at ``f_hz`` on its terminals' nodes (a Vsource with its EMFs on its
    first terminal's conductors, zero on its second's)."""
    on = tuple(k for t in branch.terminals for k in nodes.nodes(t.bus, t.conductors))
    emf = None
    if isinstance(branch.model, Vsource):
        emf = np.concatenate([vsource_emf(branch.model), np.zeros(branch.model.n_phases, dtype=complex)])
    return Stamp(_YPRIM[type(branch.model)](branch.model, f_hz), on, emf)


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


def _rated_admittance(groups: list[LoadGroup], n_node: int) -> sp.csr_array:
    """Each load unit's admittance at its rated voltage, (p - jq) / V_base^2, between its nodes."""
    stamps = []
    for g in groups:
        for f, t, vb, p, q in zip(g.node_from, g.node_to, g.v_base_v, g.p_w, g.q_var, strict=True):
            y = complex(p, -q) / vb**2
            stamps.append(Stamp(np.array([[y, -y], [-y, y]]), (int(f), int(t))))
    return admittance(stamps, n_node)


def _bus_bases_v(voltage_bases_kv: tuple[float, ...], nodes: Nodes, v: np.ndarray) -> np.ndarray:
    """Each node's base (V, to ground): its bus's listed base (kV line to line) nearest the
    no-load line-to-line voltage of the bus's first node; without listed bases, that voltage."""
    bases = np.asarray(voltage_bases_kv, dtype=float)
    first: dict[str, float] = {}
    for k, bus in enumerate(nodes.bus_of):
        first.setdefault(bus, abs(v[k]) * math.sqrt(3.0) / 1000.0)
    out = np.empty(len(nodes.names))
    for k, bus in enumerate(nodes.bus_of):
        kv = first[bus]
        if bases.size:
            kv = float(bases[np.argmin(np.abs(bases - kv))])
        out[k] = kv * 1000.0 / math.sqrt(3.0)
    return out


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


def _refuse_unreached(eq: PhaseEquations, nodes: Nodes, circuit: PhaseCircuit) -> None:
    """Nodes that no element joins to a source have no voltage (their admittance is singular,
    or they are de-energised): named with the elements on them, instead of a Newton that
    meets NaN."""
    _, component = connected_components(abs(eq.y), directed=False)
    fed = np.unique(component[np.abs(eq.i_source_a) > 0])
    unreached = [nodes.names[k] for k in np.flatnonzero(~np.isin(component, fed))]
    if unreached:
        buses = sorted({name.rsplit(".", 1)[0] for name in unreached})
        what = (
            f"no element joins bus(es) {_shown(buses)} (nodes {_shown(unreached)}; on them: "
            f"{_shown(_elements_on(circuit, set(unreached)))}) to a source: isolated parts of a circuit are not solved"
        )
        raise CaseError(what, circuit.source)


def build_network(circuit: PhaseCircuit, f_hz: float | None = None) -> PhaseNetwork:
    """The circuit's node equations at ``f_hz`` (its base frequency by default), the no-load
    start and the node bases."""
    f = circuit.base_frequency_hz if f_hz is None else f_hz
    nodes = Nodes()
    stamps = tuple(branch_stamp(b, nodes, f) for b in circuit.branches)
    groups = _load_groups(circuit.injections, nodes)
    n = len(nodes.names)
    eq = equations(stamps, groups, n, np.ones(n), S_BASE_VA)
    _refuse_unreached(eq, nodes, circuit)
    v_start = np.asarray(spla.spsolve((eq.y + _rated_admittance(groups, n)).tocsc(), eq.i_source_a), dtype=complex)
    v_base = _bus_bases_v(circuit.voltage_bases_kv, nodes, v_start)
    return PhaseNetwork(circuit, nodes, stamps, replace(eq, v_base_v=v_base), v_start, v_base, f)


def with_taps(network: PhaseNetwork, taps: Taps) -> PhaseNetwork:
    """The network with the named transformers at ``taps``: only their stamps are rebuilt, and
    Y changes by their difference; nodes, bases and start stay."""
    circuit = network.circuit.with_taps(taps)
    stamps = list(network.stamps)
    old: list[Stamp] = []
    new: list[Stamp] = []
    for name in taps:
        k, _ = circuit.transformer(name)
        if circuit.branches[k] is network.circuit.branches[k]:
            continue
        old.append(stamps[k])
        stamps[k] = branch_stamp(circuit.branches[k], network.nodes, network.f_hz)
        new.append(stamps[k])
    n = len(network.nodes.names)
    y = network.equations.y + admittance(new, n) - admittance(old, n)
    return replace(network, circuit=circuit, stamps=tuple(stamps), equations=replace(network.equations, y=y))


def round_off_floor_pu(eq: PhaseEquations, v: np.ndarray) -> float:
    """The current mismatch (p.u., as ``newton.solve`` measures it) that round-off alone leaves:
    8 ulps of the largest sum |Y_kj| |V_j| at a node. A stiff source or a transformer of tiny
    impedance makes it far larger than 1e-12 (1e-8 on the IEEE 13-node feeder's substation)."""
    scale = abs(eq.y) @ np.abs(v)
    return float(8.0 * np.finfo(float).eps * np.max(scale * eq.v_base_v) / eq.s_base_va)


def solve_network(
    network: PhaseNetwork, tol_pu: float = 1e-10, max_iter: int = 30, start: np.ndarray | None = None
) -> NetworkSolution:
    """The network's power flow by Newton from ``start`` (the no-load start by default), to
    ``tol_pu`` or the mismatch round-off leaves, whichever is larger; ConvergenceError otherwise."""
    v0 = network.v_start if start is None else start
    tol = max(tol_pu, round_off_floor_pu(network.equations, v0))
    return NetworkSolution(network, solve(network.equations, v0, tol, max_iter))


__all__ = [
    "GROUND",
    "NetworkSolution",
    "PhaseNetwork",
    "branch_stamp",
    "build_network",
    "round_off_floor_pu",
    "solve_network",
    "with_taps",
]
