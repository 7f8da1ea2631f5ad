"""A balanced case's network in phase coordinates: three nodes a bus, every element its
positive-sequence values on each phase, loads drawing a third of their power per phase.

The compiled network (``mgflow.network``) is in per unit of the three-phase power base and
each node's line-to-line voltage base; a per-unit admittance y between nodes i and j is
y S / (3 V_i V_j) siemens between their phases, V the phase-to-ground bases. So a balanced
case solves here to its positive-sequence solution: the phase path's truth on every network
the balanced power flow takes.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import scipy.sparse as sp

from mgflow import devices, kinds
from mgflow.errors import CaseError
from mgflow.kinds import power_load
from mgflow.kinds.base import LoadKind
from mgflow.network import Admittance, Network
from mgflow.unbalanced.island import HeldSources, IslandEquations, PhaseSecondary, UnitTable
from mgflow.unbalanced.network import Nodes
from mgflow.unbalanced.newton import GROUND, LoadGroup, PhaseEquations

PHASES = (1, 2, 3)
ROTATION = np.exp(-2j * np.pi / 3 * np.arange(3))  # a, b, c of a positive-sequence set


def _refuse_unsupported(net: Network, taken: tuple[str, ...]) -> None:
    for sid, kind in zip(net.sources.ids, net.sources.kind, strict=True):
        if kind not in taken:
            raise CaseError(
                f"the phase-coordinate power flow takes {' and '.join(taken)} sources here, not {kind}",
                net.case.source,
                "sources",
                sid,
                "kind",
            )


def phase_admittance(y_pu: sp.csr_matrix, v_phase_v: np.ndarray, s_base_va: float) -> sp.csr_array:
    """The balanced network's Y (p.u., ``mgflow.network.Admittance``) on each phase, in
    siemens: y_ij S / (3 V_i V_j) between the same phases of nodes i and j (phases of node k
    at 3k..3k+2), so that the phase path takes every element by the balanced path's own laws."""
    d = sp.diags_array(np.sqrt(s_base_va / 3.0) / v_phase_v)
    return sp.csr_array(sp.kron(d @ y_pu @ d, sp.eye_array(3), format="csr"))


def _loads(net: Network, nodes: Nodes, v_phase_v: np.ndarray) -> list[LoadGroup]:
    """Each power load's law on each phase, and the pq sources as constant-power loads
    drawing minus their injection."""
    pl = net.power_loads
    groups: list[LoadGroup] = []
    columns = {"alpha": pl.alpha, "beta": pl.beta, "kpf": pl.kpf, "kqf": pl.kqf}
    for kind, rows in kinds.groups(pl, kinds.LOAD_KINDS):
        groups.append(_group(kind, net, nodes, pl.node[rows], pl.p_pu[rows], pl.q_pu[rows], v_phase_v,
                             tuple(columns[p][rows] for p in kind.parameters)))  # fmt: skip
    src = net.sources
    pq = np.array([kind == "pq" for kind in src.kind], dtype=bool)
    if pq.any():
        zero = np.zeros(int(pq.sum()))
        groups.append(_group(power_load.KIND, net, nodes, src.node[pq], -src.p_pu[pq], -src.q_pu[pq], v_phase_v,
                             (zero, zero, zero, zero)))  # fmt: skip
    return groups


def _group(
    kind: LoadKind,
    net: Network,
    nodes: Nodes,
    node: np.ndarray,
    p_pu: np.ndarray,
    q_pu: np.ndarray,
    v_phase_v: np.ndarray,
    parameters: tuple[np.ndarray, ...],
) -> LoadGroup:
    per_phase_w = net.s_base_va / 3
    on = np.array([nodes.nodes(net.node_ids[n], PHASES) for n in node], dtype=np.int64).reshape(-1)
    return LoadGroup(
        kind,
        on,
        np.full(on.size, GROUND),
        np.repeat(v_phase_v[node], 3),
        np.repeat(p_pu * per_phase_w, 3),
        np.repeat(q_pu * per_phase_w, 3),
        tuple(np.repeat(x, 3) for x in parameters),
    )


GRID_SOURCES = ("slack", "pq")


def phase_equations(net: Network, taken: tuple[str, ...] = GRID_SOURCES) -> tuple[PhaseEquations, Nodes]:
    """The network's node equations in phase coordinates, its slack buses' phases held; the
    nodes of bus k are 3k, 3k + 1, 3k + 2. Sources of kinds not ``taken`` are refused."""
    _refuse_unsupported(net, taken)
    v_phase_v = net.node_v_base_kv * 1e3 / np.sqrt(3)
    nodes = Nodes()
    for bus in net.node_ids:
        nodes.nodes(bus, PHASES)
    src = net.sources
    slack = [s for s, kind in enumerate(src.kind) if kind == "slack"]
    fixed = np.array([3 * int(src.node[s]) + k for s in slack for k in range(3)], dtype=np.int64)
    v_fixed = np.array(
        [
            v_phase_v[src.node[s]] * src.v_pu[s] * np.exp(1j * src.angle_rad[s]) * ROTATION[k]
            for s in slack
            for k in range(3)
        ],
        dtype=complex,
    )
    eq = PhaseEquations(
        phase_admittance(Admittance(net).at(1.0), v_phase_v, net.s_base_va),
        np.zeros(3 * net.n_node, dtype=complex),
        np.repeat(v_phase_v, 3),
        net.s_base_va / 3,
        tuple(_loads(net, nodes, v_phase_v)),
    )
    return replace(eq, fixed=fixed, v_fixed=v_fixed), nodes


def _units(net: Network, v_phase_v: np.ndarray, y2_s: np.ndarray | None) -> UnitTable:
    units = net.units
    s_base, w_nom = net.s_base_va, net.omega_nom_rad_s
    ki = net.secondary.ki if net.secondary is not None else 0.0
    kind = tuple(kinds.UNIT_CODES[int(code)] for code in units.control)
    gain = np.array([k.gain(kp, w_nom, ki, s_base) for k, kp in zip(kind, units.kp_rad_s_w, strict=True)], dtype=float)
    m = len(units.ids)
    return UnitTable(
        units.ids,
        3 * units.node[:, None] + np.arange(3)[None, :],
        v_phase_v[units.node],
        kind,
        units.p_set_pu,
        units.q_set_pu,
        units.v_set_pu,
        gain,
        np.asarray(devices.voltage_gain_pu(units.kq_v_var, units.v_base_v, s_base), dtype=float),
        units.controller,
        np.zeros(m, dtype=complex) if y2_s is None else y2_s,
        np.zeros(m, dtype=complex),
        s_base,
    )


def _secondary(net: Network, v_phase_v: np.ndarray) -> PhaseSecondary | None:
    sec = net.secondary
    if sec is None:
        return None
    restore = np.asarray(sec.restore_node, dtype=np.int64)
    return PhaseSecondary(
        3 * sec.node + np.arange(3),
        sec.angle0_rad,
        3 * restore[:, None] + np.arange(3)[None, :],
        v_phase_v[restore],
        np.asarray(sec.v_ref_pu, dtype=float),
    )


class _BalancedFrequency:
    """The balanced Y(nu) and dY/dnu (``mgflow.network.Admittance``) on each phase."""

    def __init__(self, admittance: Admittance, v_phase_v: np.ndarray, s_base_va: float) -> None:
        self._admittance, self._v, self._s = admittance, v_phase_v, s_base_va

    def admittance(self, nu: float) -> sp.csr_array:
        return phase_admittance(self._admittance.at(nu), self._v, self._s)

    def slope(self, nu: float) -> sp.csr_array:
        return phase_admittance(self._admittance.derivative_at(nu), self._v, self._s)


def island_equations(net: Network, y2_s: np.ndarray | None = None) -> tuple[IslandEquations, Nodes]:
    """The network with its grid-forming units in phase coordinates, its admittance at every
    frequency by the balanced path's laws; each unit's negative-sequence admittance ``y2_s``
    (siemens; open where None), its zero sequence open (a three-leg bridge)."""
    eq, nodes = phase_equations(net, (*GRID_SOURCES, "pv"))
    v_phase_v = net.node_v_base_kv * 1e3 / np.sqrt(3)
    at = _BalancedFrequency(Admittance(net), v_phase_v, net.s_base_va)
    units, secondary = _units(net, v_phase_v, y2_s), _secondary(net, v_phase_v)
    return IslandEquations(eq, at, units, secondary, _held(net, v_phase_v), net.frequency_fixed), nodes


def _held(net: Network, v_phase_v: np.ndarray) -> HeldSources:
    src = net.sources
    pv = np.array([kind == "pv" for kind in src.kind], dtype=bool)
    node = src.node[pv]
    return HeldSources(
        tuple(i for i, k in zip(src.ids, pv, strict=True) if k),
        3 * node[:, None] + np.arange(3)[None, :],
        v_phase_v[node],
        src.p_pu[pv] * net.s_base_va,
        src.v_pu[pv],
    )
