"""An OpenDSS circuit (``mgflow.dss.read_dss``) as phase-coordinate node equations, and its solution.

Every enabled element lands on nodes named ``<bus>.<k>`` as OpenDSS names them (bus lower-case,
k its conductor's node number; 0, the earth, is no node): Vsource (Thevenin: its impedance and
its Norton current), Line, Transformer, Capacitor, Reactor as admittance stamps; Load, Generator
and PVSystem as load groups by their laws of |V|. Controls do not act here (``regcontrol`` runs
RegControl's loop; CapControl is not modelled: capacitors stay as the script leaves them): a
transformer's taps are its script's unless ``taps`` gives them (by transformer name, one per
winding), e.g. the taps a control loop settled on.

The start is the no-load solution with each load's admittance at its rated voltage in the
network (OpenDSS's own first guess); each node's base is its bus's voltage base as OpenDSS's
Calcvoltagebases picks it (the listed base nearest the bus's no-load line-to-line voltage).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components

from mgflow.dss import DssCircuit, DssObject
from mgflow.errors import CaseError
from mgflow.unbalanced import dss_branches as br
from mgflow.unbalanced.dss_lines import LineCodes
from mgflow.unbalanced.dss_loads import Unit, generator_units, load_groups, load_units, pv_units
from mgflow.unbalanced.dss_values import unmapped
from mgflow.unbalanced.network import Nodes, Stamp, admittance, equations
from mgflow.unbalanced.newton import GROUND, PhaseEquations, PhaseSolution, solve

S_BASE_VA = 1.0e6  # the mismatch's power base (a scale for the tolerance only)
# Classes that hold data, measure, or control (controls act through ``taps``), not elements.
_LIBRARY = ("linecode", "linegeometry", "linespacing", "wiredata", "cndata", "tsdata", "xfmrcode", "loadshape")
_PASSIVE = frozenset((*_LIBRARY, "energymeter", "monitor", "regcontrol", "capcontrol"))


@dataclass(frozen=True)
class DssNetwork:
    """A circuit's node equations, its nodes, the start and each node's base voltage (V)."""

    equations: PhaseEquations
    nodes: Nodes
    v_start: np.ndarray
    v_base_v: np.ndarray
    notes: tuple[str, ...] = ()  # what the network leaves as the script has it (CapControl)


@dataclass(frozen=True)
class DssSolution:
    network: DssNetwork
    solution: PhaseSolution
    elapsed_s: float  # from the read circuit to the solution

    def voltages(self) -> dict[str, complex]:
        """Each node's voltage to ground (V) by its name ``<bus>.<k>``."""
        return dict(zip(self.network.nodes.names, self.solution.v.tolist(), strict=True))


def _element(
    obj: DssObject, circuit: DssCircuit, nodes: Nodes, taps: Mapping[str, tuple[float, ...]], codes: LineCodes
) -> tuple[list[Stamp], list[Unit]]:
    cls = obj.cls.lower()
    if cls == "vsource":
        return [br.vsource_stamp(obj, circuit, nodes)], []
    if cls == "line":
        return [br.line_stamp(obj, circuit, nodes, codes)], []
    if cls == "transformer":
        return [br.transformer_stamp(obj, circuit, nodes, taps)], []
    if cls == "capacitor":
        stamp = br.capacitor_stamp(obj, circuit, nodes)
        return ([stamp] if stamp is not None else []), []
    if cls == "reactor":
        return [br.reactor_stamp(obj, circuit, nodes)], []
    if cls == "load":
        return [], load_units(obj, circuit, nodes)
    if cls == "generator":
        return [], generator_units(obj, circuit, nodes)
    if cls == "pvsystem":
        return [], pv_units(obj, circuit, nodes)
    raise unmapped(obj, f"OpenDSS class {obj.cls} is not mapped to the phase network")


def _unit_admittance(units: list[Unit], n_node: int) -> sp.csr_array:
    """Each unit's admittance at its rated voltage, (p - jq) / V_base^2, between its nodes."""
    stamps = []
    for u in units:
        y = complex(u.p_w, -u.q_var) / u.v_base_v**2
        stamps.append(Stamp(np.array([[y, -y], [-y, y]]), (u.node_from, u.node_to)))
    return admittance(stamps, n_node)


def _bus_bases_v(circuit: DssCircuit, nodes: Nodes, v: np.ndarray) -> np.ndarray:
    """Each node's base (V, to ground): its bus's listed base (kV line to line) nearest the
    no-load line-to-line voltage of the bus's first node; without listed bases, that voltage."""
    bases = np.asarray(circuit.voltage_bases_kv, dtype=float)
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


def dss_network(circuit: DssCircuit, taps: Mapping[str, tuple[float, ...]] | None = None) -> DssNetwork:
    """The circuit's node equations (every enabled element), the no-load start and node bases."""
    nodes = Nodes()
    stamps: list[Stamp] = []
    units: list[Unit] = []
    lower_taps = {name.lower(): t for name, t in (taps or {}).items()}
    codes: LineCodes = {}
    for obj in circuit.objects:
        if obj.enabled and obj.cls.lower() not in _PASSIVE:
            s, u = _element(obj, circuit, nodes, lower_taps, codes)
            stamps += s
            units += u
    n = len(nodes.names)
    eq = equations(stamps, load_groups(units), n, np.ones(n), S_BASE_VA)
    _refuse_unreached(eq, nodes, circuit)
    v_start = spla.spsolve((eq.y + _unit_admittance(units, n)).tocsc(), eq.i_source_a)
    v_base = _bus_bases_v(circuit, nodes, v_start)
    notes = tuple(
        f"{o.full_name} ({o.defined}): capacitor controls are not modelled; "
        f"Capacitor.{o.value('Capacitor')} stays as the script leaves it"
        for o in circuit.of_class("CapControl")
        if o.enabled
    )
    return DssNetwork(replace(eq, v_base_v=v_base), nodes, np.asarray(v_start, dtype=complex), v_base, notes)


def _refuse_unreached(eq: PhaseEquations, nodes: Nodes, circuit: DssCircuit) -> None:
    """Nodes that no element joins to a source have no voltage (their admittance is singular,
    or they are de-energised): named, instead of a Newton that meets NaN."""
    _, component = connected_components(abs(eq.y), directed=False)
    fed = np.unique(component[np.abs(eq.i_source_a) > 0])
    unreached = sorted({nodes.bus_of[k] for k in np.flatnonzero(~np.isin(component, fed))})
    if unreached:
        shown = ", ".join(unreached[:10]) + (f" and {len(unreached) - 10} more" if len(unreached) > 10 else "")
        raise CaseError(
            f"no element joins bus(es) {shown} to a source: isolated parts of a circuit are not solved",
            str(circuit.source),
        )


def round_off_floor_pu(eq: PhaseEquations, v: np.ndarray) -> float:
    """The current mismatch (p.u., as ``newton.solve`` measures it) that round-off alone leaves:
    8 ulps of the largest sum |Y_kj| |V_j| at a node. A stiff source or a transformer of tiny
    impedance makes it far larger than 1e-12 (1e-8 on the IEEE 13-node feeder's substation)."""
    scale = abs(eq.y) @ np.abs(v)
    return float(8.0 * np.finfo(float).eps * np.max(scale * eq.v_base_v) / eq.s_base_va)


def solve_dss(
    circuit: DssCircuit,
    taps: Mapping[str, tuple[float, ...]] | None = None,
    tol_pu: float = 1e-10,
    max_iter: int = 30,
) -> DssSolution:
    """The circuit's power flow by Newton from the no-load start, to ``tol_pu`` or the mismatch
    round-off leaves, whichever is larger; ConvergenceError otherwise."""
    start = time.perf_counter()
    net = dss_network(circuit, taps)
    tol = max(tol_pu, round_off_floor_pu(net.equations, net.v_start))
    sol = solve(net.equations, net.v_start, tol, max_iter)
    return DssSolution(net, sol, time.perf_counter() - start)


__all__ = ["GROUND", "DssNetwork", "DssSolution", "dss_network", "solve_dss"]
