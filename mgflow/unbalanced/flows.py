"""What flows in a solved phase network: each element's conductor currents and powers, its
losses, and each load unit's power, as OpenDSS's CktElement.Currents, Powers and Losses report them.

A branch's conductor currents are I = Yprim (V - e), into the element at each of its terminals'
conductors in the model's order (V the conductors' voltages to ground, zero on the earth; e a
source's internal voltage, zero elsewhere). A load, generator or PV system draws each unit's
current by its kind's law of |V| across the unit (``newton.load_currents``, the Newton's own
law); its conductors are the units' from-ends, then their to-ends where those are other
conductors (a wye load's neutral, or the earth, last), as OpenDSS orders a load's. Each
conductor's power is S = V conj(I) with V to ground, so an element's losses are the sum of its
conductors' powers (a source's is minus what it delivers, a generator's minus what it feeds).
As OpenDSS's Circuit.Losses, the circuit's losses are those of its series elements: a capacitor
or reactor whose terminals are all on one bus (a shunt: OpenDSS's IsShunt) is counted apart.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from mgflow.phase import Capacitor, Reactor, ReactorMatrix, Vsource
from mgflow.unbalanced.build import GROUND, NetworkSolution
from mgflow.unbalanced.circuit import Branch, Node
from mgflow.unbalanced.newton import load_currents

# what an element is to the power balance: a source (its "losses" are minus what it delivers), a
# series element (its losses are the circuit's), a shunt to earth, a load or grid-feeding unit
Role = Literal["source", "series", "shunt", "injection"]


@dataclass(frozen=True)
class ElementFlow:
    """One element's conductors, terminal by terminal: the terminal (1-based) and the node
    ``(bus, k)`` each lands on (k = 0: the earth), the current into the element there (A) and
    its power V conj(I) (VA)."""

    name: str
    terminal: tuple[int, ...]
    node: tuple[Node, ...]
    current_a: np.ndarray
    power_va: np.ndarray
    role: Role = "injection"

    @property
    def losses_va(self) -> complex:
        return complex(np.sum(self.power_va))


@dataclass(frozen=True)
class UnitFlow:
    """One unit (piece) of a load, generator or PV system: the nodes it is drawn between, |V|
    across it in p.u. of its base, the power it draws (VA; a source's negative) and its current (A)."""

    name: str
    node_from: Node
    node_to: Node
    v_pu: float
    power_va: complex
    current_a: complex


@dataclass(frozen=True)
class Flows:
    branches: tuple[ElementFlow, ...]  # in the circuit's order
    injections: tuple[ElementFlow, ...]  # loads, generators and PV systems, in the circuit's order
    units: tuple[UnitFlow, ...]  # each injection's pieces, in the same order

    def _sum_va(self, role: Role) -> complex:
        return sum((b.losses_va for b in self.branches if b.role == role), 0j)

    def source_power_va(self) -> complex:
        """What the sources deliver (OpenDSS's Circuit.TotalPower with its sign turned)."""
        return -self._sum_va("source")

    def losses_va(self) -> complex:
        """The series elements' losses (OpenDSS's Circuit.Losses): lines, transformers, series
        capacitors and reactors."""
        return self._sum_va("series")

    def shunt_power_va(self) -> complex:
        """What the shunt capacitors and reactors draw (a capacitor's Q is negative)."""
        return self._sum_va("shunt")

    def load_power_va(self) -> complex:
        """What the loads draw, less what generators and PV systems feed."""
        return sum((u.power_va for u in self.units), 0j)


def _role(branch: Branch) -> Role:
    if isinstance(branch.model, Vsource):
        return "source"
    shunt_model = isinstance(branch.model, Capacitor | Reactor | ReactorMatrix)
    return "shunt" if shunt_model and len({t.bus for t in branch.terminals}) == 1 else "series"


def _branch_flows(solved: NetworkSolution) -> list[ElementFlow]:
    net, v = solved.network, solved.solution.v
    flows = []
    for branch, stamp in zip(net.circuit.branches, net.stamps, strict=True):
        nodes = np.asarray(stamp.nodes, dtype=np.int64)
        v_cond = np.where(nodes == GROUND, 0.0, v[np.maximum(nodes, 0)])
        current = stamp.yprim_s @ (v_cond if stamp.emf_v is None else v_cond - stamp.emf_v)
        terminal = tuple(k + 1 for k, t in enumerate(branch.terminals) for _ in t.conductors)
        node = tuple((t.bus, c) for t in branch.terminals for c in t.conductors)
        flows.append(ElementFlow(branch.name, terminal, node, current, v_cond * np.conj(current), _role(branch)))
    return flows


def _unit_currents(solved: NetworkSolution) -> list[np.ndarray]:
    """Each injection's pieces' currents (A, from node_from to node_to), from the network's load
    groups: ``build`` gathers the pieces by kind, in order of the injections and their pieces."""
    groups = solved.network.equations.loads
    currents = [load_currents(solved.solution.v, g)[0] for g in groups]
    group_of = {g.kind.name: k for k, g in enumerate(groups)}
    taken = [0] * len(groups)
    out = []
    for inj in solved.network.circuit.injections:
        k = group_of[inj.kind.name]
        out.append(currents[k][taken[k] : taken[k] + len(inj.pieces)])
        taken[k] += len(inj.pieces)
    assert taken == [g.node_from.size for g in groups], "the load groups do not hold the injections' pieces"
    return out


def _voltage(solved: NetworkSolution, node: Node) -> complex:
    bus, k = node
    return 0j if k == 0 else complex(solved.solution.v[solved.network.nodes.index[f"{bus}.{k}"]])


def _injection_flows(solved: NetworkSolution) -> tuple[list[ElementFlow], list[UnitFlow]]:
    elements, units = [], []
    for inj, current in zip(solved.network.circuit.injections, _unit_currents(solved), strict=True):
        ends = [p.node_from for p in inj.pieces]
        ends += [n for n in dict.fromkeys(p.node_to for p in inj.pieces) if n not in ends]
        into = dict.fromkeys(ends, 0j)
        for piece, i in zip(inj.pieces, current.tolist(), strict=True):
            into[piece.node_from] += i
            into[piece.node_to] -= i
            drop = _voltage(solved, piece.node_from) - _voltage(solved, piece.node_to)
            units.append(
                UnitFlow(inj.name, piece.node_from, piece.node_to, abs(drop) / inj.v_base_v, drop * i.conjugate(), i)
            )
        i_cond = np.array([into[n] for n in ends], dtype=complex)
        v_cond = np.array([_voltage(solved, n) for n in ends], dtype=complex)
        elements.append(ElementFlow(inj.name, (1,) * len(ends), tuple(ends), i_cond, v_cond * np.conj(i_cond)))
    return elements, units


def network_flows(solved: NetworkSolution) -> Flows:
    """Every element's conductor currents and powers and every load unit's power at the solution."""
    elements, units = _injection_flows(solved)
    return Flows(tuple(_branch_flows(solved)), tuple(elements), tuple(units))


__all__ = ["ElementFlow", "Flows", "UnitFlow", "network_flows"]
