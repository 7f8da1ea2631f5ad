"""What ``mgflow solve FEEDER.dss`` reports: every node's voltage, each bus's sequence
voltages and unbalance, the regulators' final taps.

``nodes`` rows are ``{id: "<bus>.<k>", bus, phase, v_kv, angle_deg, v_pu}``: k the conductor
as OpenDSS numbers it (1, 2, 3, 4 for a, b, c, n), ``v_kv`` its voltage to ground, ``v_pu``
on its bus's phase base. ``buses`` holds positive-sequence values (``v_pu``, ``angle_deg``,
``v_kv`` line to line, as a balanced result's ``buses``) and ``v0_pu``, ``v2_pu`` and the
voltage unbalance factor ``vuf_pct`` = 100 |V2| / |V1| where the bus has phases a, b and c
(null elsewhere).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mgflow.phase.transforms import fortescue
from mgflow.results import FileContent, KeyedTable, ResultMethods, table_files
from mgflow.unbalanced.regcontrol import RegulatedSolution

PHASE_LETTERS = {1: "a", 2: "b", 3: "c", 4: "n"}
TABLES = ("nodes", "buses", "regulators")


def _node_rows(regulated: RegulatedSolution) -> list[dict[str, Any]]:
    net = regulated.solution.network
    v = regulated.solution.solution.v
    return [
        {
            "id": name,
            "bus": net.nodes.bus_of[k],
            "phase": PHASE_LETTERS.get(net.nodes.conductor_of[k], str(net.nodes.conductor_of[k])),
            "v_kv": abs(v[k]) / 1e3,
            "angle_deg": math.degrees(float(np.angle(v[k]))),
            "v_pu": abs(v[k]) / net.v_base_v[k],
        }
        for k, name in enumerate(net.nodes.names)
    ]


def _bus_row(bus: str, regulated: RegulatedSolution) -> dict[str, Any]:
    net = regulated.solution.network
    index = net.nodes.index
    row: dict[str, Any] = {"id": bus, "v_pu": None, "angle_deg": None, "v_kv": None}
    row |= {"v0_pu": None, "v2_pu": None, "vuf_pct": None}
    abc = [index.get(f"{bus}.{k}") for k in (1, 2, 3)]
    if None in abc:
        return row
    nodes = np.array(abc, dtype=np.int64)
    v0, v1, v2 = fortescue(regulated.solution.solution.v[nodes])
    base_v = float(net.v_base_v[nodes[0]])
    row |= {
        "v_pu": abs(v1) / base_v,
        "angle_deg": math.degrees(float(np.angle(v1))),
        "v_kv": abs(v1) * math.sqrt(3) / 1e3,
        "v0_pu": abs(v0) / base_v,
        "v2_pu": abs(v2) / base_v,
        "vuf_pct": 100 * abs(v2) / abs(v1) if abs(v1) > 0 else None,
    }
    return row


def _regulator_rows(regulated: RegulatedSolution) -> list[dict[str, Any]]:
    return [
        {"id": r.name, "transformer": r.transformer, "tap_pu": r.tap_pu, "v_regulated_v": r.v_control_v}
        for r in regulated.regulators
    ]


@dataclass(frozen=True)
class UnbalancedResult(ResultMethods):
    """The phase-coordinate power flow of an OpenDSS circuit; ``to_dict`` is ``--json``."""

    case_name: str
    iterations: int
    control_iterations: int
    mismatch_history: list[float]
    mismatch_pu: float  # the last, in p.u. of each node's base current
    frequency_hz: float
    vuf_limit_pct: float
    solution: Mapping[str, KeyedTable]
    warnings: list[str]
    notes: list[str]
    timings_s: Mapping[str, float] = field(default_factory=dict)

    @property
    def status(self) -> str:
        return "converged"

    def tables(self) -> Mapping[str, KeyedTable]:
        return self.solution

    def to_dict(self) -> dict[str, Any]:
        return {
            "case": self.case_name,
            "status": self.status,
            "converged": True,
            "iterations": self.iterations,
            "control_iterations": self.control_iterations,
            "mismatch_history": self.mismatch_history,
            "mismatch_pu": self.mismatch_pu,
            "frequency_hz": self.frequency_hz,
            "vuf_limit_pct": self.vuf_limit_pct,
            **{name: self.solution[name].records() for name in TABLES},
            "warnings": self.warnings,
            "notes": self.notes,
            "timings_s": dict(self.timings_s),
        }

    def files(self) -> Mapping[str, FileContent]:
        """result.json and nodes.csv, buses.csv, regulators.csv (where there are any)."""
        return table_files(self.to_dict(), TABLES, "result.json")


def _unbalance_warnings(buses: list[dict[str, Any]], limit_pct: float) -> list[str]:
    over = [b for b in buses if b["vuf_pct"] is not None and b["vuf_pct"] > limit_pct]
    if not over:
        return []
    worst = max(over, key=lambda b: b["vuf_pct"])
    return [
        f"voltage unbalance above {limit_pct:g} % (EN 50160) at {len(over)} bus(es): "
        + ", ".join(b["id"] for b in over[:10])
        + (" ..." if len(over) > 10 else "")
        + f"; worst {worst['vuf_pct']:.2f} % at {worst['id']}"
    ]


def build_result(
    name: str, regulated: RegulatedSolution, frequency_hz: float, vuf_limit_pct: float, notes: list[str]
) -> UnbalancedResult:
    net = regulated.solution.network
    nodes = _node_rows(regulated)
    buses = [_bus_row(bus, regulated) for bus in dict.fromkeys(net.nodes.bus_of)]
    sol = regulated.solution.solution
    return UnbalancedResult(
        name,
        sol.iterations,
        regulated.control_iterations,
        list(sol.history_pu),
        sol.mismatch_pu,
        frequency_hz,
        vuf_limit_pct,
        {
            "nodes": KeyedTable.from_rows(nodes, names=("id", "bus", "phase", "v_kv", "angle_deg", "v_pu")),
            "buses": KeyedTable.from_rows(
                buses, names=("id", "v_pu", "angle_deg", "v_kv", "v0_pu", "v2_pu", "vuf_pct")
            ),
            "regulators": KeyedTable.from_rows(
                _regulator_rows(regulated), names=("id", "transformer", "tap_pu", "v_regulated_v")
            ),
        },
        _unbalance_warnings(buses, vuf_limit_pct),
        notes,
        {"solve": sol.elapsed_s},
    )
