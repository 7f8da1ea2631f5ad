"""The voltage profile of a feeder: each bus's distance from the source and, per line and
conductor, the segment OpenDSS's ``plot profile`` draws from the line's first bus to its second.

Distances run breadth first from the sources' buses (an island's: its grid-forming units') along
the branches that join buses: a line counts its length (km, as ``Branch.length_km`` reads the
script's units), a transformer, a series reactor or capacitor and a switch nothing.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any

from mgflow.phase import Vsource
from mgflow.unbalanced.circuit import Branch, PhaseCircuit

PHASE_LETTERS = {1: "a", 2: "b", 3: "c", 4: "n"}


def _length_km(branch: Branch) -> float:
    return 0.0 if branch.length_km is None else branch.length_km


def distances_km(circuit: PhaseCircuit) -> dict[str, float]:
    """Each bus reached from a source or a grid-forming unit: its distance along the feeder (km)."""
    joined: dict[str, list[tuple[str, float]]] = {}
    starts: list[str] = [u.terminal.bus for u in circuit.units]
    for b in circuit.branches:
        if isinstance(b.model, Vsource):
            starts.append(b.terminals[0].bus)
            continue
        length = _length_km(b)
        first = b.terminals[0].bus
        for t in b.terminals[1:]:
            if t.bus != first:
                joined.setdefault(first, []).append((t.bus, length))
                joined.setdefault(t.bus, []).append((first, length))
    distance = dict.fromkeys(starts, 0.0)
    queue = deque(distance)
    while queue:
        bus = queue.popleft()
        for other, length in joined.get(bus, ()):
            if other not in distance:
                distance[other] = distance[bus] + length
                queue.append(other)
    return distance


def profile_rows(circuit: PhaseCircuit, v_pu: Mapping[str, float]) -> list[dict[str, Any]]:
    """One row per line conductor on a phase or neutral at both ends: ``{id: "<line>.<k>", line,
    phase, bus_from, bus_to, distance_from_km, distance_to_km, v_from_pu, v_to_pu}`` (k the
    conductor, 1-based; ``v_pu`` each node's |V| on its base, by ``<bus>.<k>``)."""
    distance = distances_km(circuit)
    rows = []
    for b in circuit.branches:
        if b.length_km is None or len(b.terminals) != 2:
            continue
        one, two = b.terminals
        if one.bus not in distance or two.bus not in distance:
            continue
        for k, (c1, c2) in enumerate(zip(one.conductors, two.conductors, strict=True), start=1):
            if c1 == 0 or c2 == 0:
                continue
            rows.append(
                {
                    "id": f"{b.name}.{k}",
                    "line": b.name,
                    "phase": PHASE_LETTERS.get(c1, str(c1)),
                    "bus_from": one.bus,
                    "bus_to": two.bus,
                    "distance_from_km": distance[one.bus],
                    "distance_to_km": distance[two.bus],
                    "v_from_pu": v_pu[f"{one.bus}.{c1}"],
                    "v_to_pu": v_pu[f"{two.bus}.{c2}"],
                }
            )
    return rows


__all__ = ["PHASE_LETTERS", "distances_km", "profile_rows"]
