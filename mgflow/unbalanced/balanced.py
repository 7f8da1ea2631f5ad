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

from mgflow import kinds
from mgflow.errors import CaseError
from mgflow.kinds import impedance_load, power_load
from mgflow.kinds.base import LoadKind
from mgflow.network import Network, branch_values
from mgflow.unbalanced.network import Nodes, Stamp, equations
from mgflow.unbalanced.newton import GROUND, LoadGroup, PhaseEquations

PHASES = (1, 2, 3)
ROTATION = np.exp(-2j * np.pi / 3 * np.arange(3))  # a, b, c of a positive-sequence set


def _refuse_unsupported(net: Network) -> None:
    if len(net.units.ids):
        raise CaseError(
            "the phase-coordinate power flow takes grid-connected networks: droop and hierarchical "
            "units in phase coordinates are not built yet",
            net.case.source,
            "dgs",
            net.units.ids[0],
        )
    for sid, kind in zip(net.sources.ids, net.sources.kind, strict=True):
        if kind not in ("slack", "pq"):
            raise CaseError(
                f"the phase-coordinate power flow takes slack and pq sources, not {kind}",
                net.case.source,
                "sources",
                sid,
                "kind",
            )


def _per_phase(y_pu: np.ndarray, scale_s: np.ndarray) -> np.ndarray:
    """A per-unit two-port or one-port on each phase: y (m x m) -> (3m x 3m), the phases of
    terminal k at rows 3k..3k+2, in siemens (``scale_s`` the m x m factors S / (3 V_i V_j))."""
    return np.kron(y_pu * scale_s, np.eye(3))


def _stamps(net: Network, nodes: Nodes, v_phase_v: np.ndarray) -> list[Stamp]:
    s_va = net.s_base_va
    three = [nodes.nodes(bus, PHASES) for bus in net.node_ids]
    stamps: list[Stamp] = []
    br = net.branches
    parts = branch_values(br, 1.0)
    for k in range(len(br.ids)):
        f, t = int(br.f[k]), int(br.t[k])
        y = np.array([[parts.yff[k], parts.yft[k]], [parts.ytf[k], parts.ytt[k]]])
        v_ends = v_phase_v[[f, t]]
        stamps.append(Stamp(_per_phase(y, s_va / (3 * np.outer(v_ends, v_ends))), (*three[f], *three[t])))
    shunt = net.g_shunt_pu + 1j * net.b_shunt_pu
    il = net.impedance_loads
    g, b = impedance_load.admittance(il.r_pu, il.x_pu, 1.0)
    np.add.at(shunt, il.node, np.asarray(g) + 1j * np.asarray(b))
    for node in np.flatnonzero(shunt):
        scale = np.array([[s_va / (3 * v_phase_v[node] ** 2)]])
        stamps.append(Stamp(_per_phase(np.array([[shunt[node]]]), scale), tuple(three[node])))
    return stamps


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


def phase_equations(net: Network) -> tuple[PhaseEquations, Nodes]:
    """The network's node equations in phase coordinates, its slack buses' phases held; the
    nodes of bus k are 3k, 3k + 1, 3k + 2."""
    _refuse_unsupported(net)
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
    eq = equations(_stamps(net, nodes, v_phase_v), _loads(net, nodes, v_phase_v), len(nodes.names),
                   np.repeat(v_phase_v, 3), net.s_base_va / 3)  # fmt: skip
    return replace(eq, fixed=fixed, v_fixed=v_fixed), nodes
