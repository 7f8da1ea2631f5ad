"""A phase circuit's parts that no branch joins: each island its own synchronous network with a
frequency of its own, as the balanced path solves its islands one by one (``mgflow.pf.islands``).

Buses are joined by every branch's terminals (a transformer's windings join their buses too);
each load, grid-feeding unit, grid-forming unit and regulator belongs to the part of its bus or
transformer; the secondary control to the part of its frequency bus, whose hierarchical units it
restores. A circuit of one part is itself.
"""

from __future__ import annotations

from dataclasses import replace

from mgflow.errors import CaseError
from mgflow.unbalanced.circuit import PhaseCircuit


def _part_of_bus(circuit: PhaseCircuit) -> dict[str, int]:
    """Each bus's part, numbered in the order the parts' first buses appear."""
    parent: dict[str, str] = {}

    def root(bus: str) -> str:
        while parent.setdefault(bus, bus) != bus:
            parent[bus] = parent[parent[bus]]
            bus = parent[bus]
        return bus

    for branch in circuit.branches:
        first = root(branch.terminals[0].bus)
        for terminal in branch.terminals[1:]:
            other = root(terminal.bus)
            if other != first:
                parent[other] = first
    buses = [*parent, *(p.node_from[0] for i in circuit.injections for p in i.pieces)]
    buses += [u.terminal.bus for u in circuit.units]
    number: dict[str, int] = {}
    return {bus: number.setdefault(root(bus), len(number)) for bus in buses}


def circuit_parts(circuit: PhaseCircuit) -> list[PhaseCircuit]:
    """One circuit per part; ``[circuit]`` when it is connected."""
    part = _part_of_bus(circuit)
    count = max(part.values(), default=0) + 1
    if count < 2:
        return [circuit]
    transformer_part = {b.name.partition(".")[2].lower(): part[b.terminals[0].bus] for b in circuit.branches}
    sec = circuit.secondary
    sec_part = None if sec is None else part.get(sec.frequency_bus[0])
    parts = []
    for k in range(count):
        units = tuple(u for u in circuit.units if part[u.terminal.bus] == k)
        if sec_part != k and any(u.kind.restored for u in units):
            raise CaseError(
                f"island {k + 1} has units under secondary control ({units[0].name}) but the secondary's frequency "
                "bus is in another island",
                circuit.source,
                "secondary",
            )
        parts.append(
            replace(
                circuit,
                name=f"{circuit.name} island {k + 1}",
                branches=tuple(b for b in circuit.branches if part[b.terminals[0].bus] == k),
                injections=tuple(i for i in circuit.injections if part[i.pieces[0].node_from[0]] == k),
                regulators=tuple(r for r in circuit.regulators if transformer_part[r.transformer] == k),
                units=units,
                secondary=sec if sec_part == k else None,
            )
        )
    return parts
