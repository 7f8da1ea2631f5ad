"""What ``mgflow solve FEEDER.dss`` reports: every node's voltage, each bus's sequence
voltages and unbalance, the regulators' final taps.

``nodes`` rows are ``{id: "<bus>.<k>", bus, phase, v_kv, angle_deg, v_pu}``: k the conductor
as OpenDSS numbers it (1, 2, 3, 4 for a, b, c, n), ``v_kv`` its voltage to ground, ``v_pu``
on its bus's phase base. ``buses`` holds positive-sequence values (``v_pu``, ``angle_deg``,
``v_kv`` line to line, as a balanced result's ``buses``) and ``v0_pu``, ``v2_pu`` and the
voltage unbalance factor ``vuf_pct`` = 100 |V2| / |V1| where the bus has phases a, b and c
(null elsewhere).

What flows (``flows``, as OpenDSS's CktElement.Currents and Powers): ``currents`` holds a row per
element, terminal and conductor, ``{id: "<element>.<terminal>.<conductor>", element, terminal,
conductor, bus, node, phase, i_a, angle_deg, p_kw, q_kvar}``: the current into the element
there, V conj(I) with V to ground; ``node`` the conductor's node number (0, phase ``earth``:
the current the element sends to earth; 4, phase ``n``: a neutral's). ``losses`` holds each
branch's losses ``{id, role, loss_kw, loss_kvar}`` (role ``series``, or ``shunt`` for a
capacitor or reactor to earth, whose "losses" are what it draws); ``injections`` each unit of a
load, generator or PV system ``{id: "<element>.<phases>", element, bus, phases, v_pu, p_kw,
q_kvar, i_a, angle_deg}`` (the power it draws, a source's negative; ``phases`` ``a`` to earth,
``an`` to the neutral, ``ab`` across two phases); ``profile`` each line conductor's segment of
the voltage profile (``mgflow.unbalanced.profile``). ``totals``: what the sources deliver, the
loads draw, the series elements lose and the shunts draw (kW, kvar).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mgflow.phase.transforms import fortescue
from mgflow.results import FileContent, KeyedTable, ResultMethods, table_files
from mgflow.unbalanced.circuit import Node
from mgflow.unbalanced.flows import Flows, network_flows
from mgflow.unbalanced.profile import PHASE_LETTERS, profile_rows
from mgflow.unbalanced.regcontrol import RegulatedSolution

TABLES = ("nodes", "buses", "regulators", "currents", "losses", "injections", "profile", "units")
_COLUMNS = {
    "nodes": ("id", "bus", "phase", "v_kv", "angle_deg", "v_pu"),
    "buses": ("id", "v_pu", "angle_deg", "v_kv", "v0_pu", "v2_pu", "vuf_pct"),
    "regulators": ("id", "transformer", "tap_pu", "v_regulated_v"),
    "currents": ("id", "element", "terminal", "conductor", "bus", "node", "phase", "i_a", "angle_deg", "p_kw",
                 "q_kvar"),
    "losses": ("id", "role", "loss_kw", "loss_kvar"),
    "injections": ("id", "element", "bus", "phases", "v_pu", "p_kw", "q_kvar", "i_a", "angle_deg"),
    "profile": ("id", "line", "phase", "bus_from", "bus_to", "distance_from_km", "distance_to_km", "v_from_pu",
                "v_to_pu"),
    "units": ("id", "bus", "p_kw", "q_kvar", "p1_kw", "q1_kvar", "p2_kw", "q2_kvar", "i1_a", "i2_a", "i0_a",
              "v1_pu", "v2_pu"),
}  # fmt: skip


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


def _letter(k: int) -> str:
    return "earth" if k == 0 else PHASE_LETTERS.get(k, str(k))


def _degrees(z: complex) -> float:
    return math.degrees(math.atan2(z.imag, z.real))


def _current_rows(flows: Flows) -> list[dict[str, Any]]:
    rows = []
    for e in (*flows.branches, *flows.injections):
        position = 0
        for k, (terminal, (bus, node), i, s) in enumerate(
            zip(e.terminal, e.node, e.current_a.tolist(), e.power_va.tolist(), strict=True)
        ):
            position = 1 if k == 0 or terminal != e.terminal[k - 1] else position + 1
            rows.append(
                {
                    "id": f"{e.name}.{terminal}.{position}",
                    "element": e.name,
                    "terminal": terminal,
                    "conductor": position,
                    "bus": bus,
                    "node": node,
                    "phase": _letter(node),
                    "i_a": abs(i),
                    "angle_deg": _degrees(i),
                    "p_kw": s.real / 1e3,
                    "q_kvar": s.imag / 1e3,
                }
            )
    return rows


def _loss_rows(flows: Flows) -> list[dict[str, Any]]:
    return [
        {"id": b.name, "role": b.role, "loss_kw": b.losses_va.real / 1e3, "loss_kvar": b.losses_va.imag / 1e3}
        for b in flows.branches
        if b.role != "source"
    ]


def _phases(node_from: Node, node_to: Node) -> str:
    return _letter(node_from[1]) + ("" if node_to[1] == 0 else _letter(node_to[1]))


def _injection_rows(flows: Flows) -> list[dict[str, Any]]:
    return [
        {
            "id": f"{u.name}.{_phases(u.node_from, u.node_to)}",
            "element": u.name,
            "bus": u.node_from[0],
            "phases": _phases(u.node_from, u.node_to),
            "v_pu": u.v_pu,
            "p_kw": u.power_va.real / 1e3,
            "q_kvar": u.power_va.imag / 1e3,
            "i_a": abs(u.current_a),
            "angle_deg": _degrees(u.current_a),
        }
        for u in flows.units
    ]


def _kw_kvar(prefix: str, s_va: complex) -> dict[str, float]:
    """{prefix_p_kw, prefix_q_kvar}; with prefix "" {p_kw, q_kvar}, with "1" {p1_kw, q1_kvar}."""
    if prefix.isdigit():
        return {f"p{prefix}_kw": s_va.real / 1e3, f"q{prefix}_kvar": s_va.imag / 1e3}
    return {
        f"{prefix}_p_kw" if prefix else "p_kw": s_va.real / 1e3,
        f"{prefix}_q_kvar" if prefix else "q_kvar": s_va.imag / 1e3,
    }


def _totals(flows: Flows) -> dict[str, float]:
    losses = flows.losses_va()
    return (
        _kw_kvar("source", flows.source_power_va())
        | _kw_kvar("load", flows.load_power_va())
        | {"loss_kw": losses.real / 1e3, "loss_kvar": losses.imag / 1e3}
        | _kw_kvar("shunt", flows.shunt_power_va())
    )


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
    totals: Mapping[str, float] = field(default_factory=dict)
    islands: list[dict[str, Any]] = field(default_factory=list)  # a circuit of several parts: each one's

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
            "totals": dict(self.totals),
            "islands": self.islands,
            "warnings": self.warnings,
            "notes": self.notes,
            "timings_s": dict(self.timings_s),
        }

    def files(self) -> Mapping[str, FileContent]:
        """result.json and a CSV per table that has rows (nodes.csv, buses.csv, regulators.csv,
        currents.csv, losses.csv, injections.csv, profile.csv)."""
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


def unit_rows(
    names: tuple[str, ...], buses: list[str], v_abc: np.ndarray, i_abc: np.ndarray, v_base_v: np.ndarray
) -> list[dict[str, Any]]:
    """Each grid-forming unit's delivered power, total and by sequence (S_k = 3 V_k conj(I_k)),
    its sequence currents and voltages (p.u. of its phase base)."""
    rows = []
    for name, bus, v, i, base in zip(names, buses, v_abc, i_abc, v_base_v, strict=True):
        _, v1, v2 = fortescue(v)
        i0, i1, i2 = fortescue(i)
        total = complex(np.sum(v * np.conj(i)))
        s1, s2 = 3 * v1 * np.conj(i1), 3 * v2 * np.conj(i2)
        rows.append(
            {"id": name, "bus": bus, "p_kw": total.real / 1e3, "q_kvar": total.imag / 1e3, "p1_kw": s1.real / 1e3,
             "q1_kvar": s1.imag / 1e3, "p2_kw": s2.real / 1e3, "q2_kvar": s2.imag / 1e3,
             "i1_a": abs(i1), "i2_a": abs(i2), "i0_a": abs(i0), "v1_pu": abs(v1) / base, "v2_pu": abs(v2) / base}
        )  # fmt: skip
    return rows


def build_result(
    name: str,
    regulated: RegulatedSolution,
    frequency_hz: float,
    vuf_limit_pct: float,
    notes: list[str],
    units: list[dict[str, Any]] | None = None,
) -> UnbalancedResult:
    """The result's tables; ``units``: an island's grid-forming units' rows (``unit_rows``)."""
    net = regulated.solution.network
    nodes = _node_rows(regulated)
    buses = [_bus_row(bus, regulated) for bus in dict.fromkeys(net.nodes.bus_of)]
    sol = regulated.solution.solution
    flows = network_flows(regulated.solution)
    v_pu = {row["id"]: row["v_pu"] for row in nodes}
    rows = {
        "nodes": nodes,
        "buses": buses,
        "regulators": _regulator_rows(regulated),
        "currents": _current_rows(flows),
        "losses": _loss_rows(flows),
        "injections": _injection_rows(flows),
        "profile": profile_rows(net.circuit, v_pu),
        "units": units or [],
    }
    return UnbalancedResult(
        name,
        sol.iterations,
        regulated.control_iterations,
        list(sol.history_pu),
        sol.mismatch_pu,
        frequency_hz,
        vuf_limit_pct,
        {table: KeyedTable.from_rows(rows[table], names=_COLUMNS[table]) for table in TABLES},
        _unbalance_warnings(buses, vuf_limit_pct),
        notes,
        {"solve": sol.elapsed_s},
        _totals(flows) | _unit_totals(rows["units"]),
    )


def _unit_totals(units: list[dict[str, Any]]) -> dict[str, float]:
    """What an island's grid-forming units deliver, where it has any."""
    if not units:
        return {}
    return {"unit_p_kw": sum(u["p_kw"] for u in units), "unit_q_kvar": sum(u["q_kvar"] for u in units)}


def merge_results(name: str, results: list[UnbalancedResult]) -> UnbalancedResult:
    """The parts' results as one: tables joined in the parts' order, totals summed, the
    frequency the parts' where they share it (NaN otherwise), each part summed up in ``islands``."""
    tables = {t: KeyedTable.from_rows([row for r in results for row in r.solution[t].records()], names=_COLUMNS[t])
              for t in TABLES}  # fmt: skip
    totals: dict[str, float] = {}
    for r in results:
        for key, value in r.totals.items():
            totals[key] = totals.get(key, 0.0) + value
    frequencies = {r.frequency_hz for r in results}
    longest = max(len(r.mismatch_history) for r in results)
    history = [max(r.mismatch_history[min(k, len(r.mismatch_history) - 1)] for r in results) for k in range(longest)]
    islands = [
        {"island": k, "nodes": len(r.solution["nodes"].records()), "frequency_hz": r.frequency_hz,
         "iterations": r.iterations, "units": [u["id"] for u in r.solution["units"].records()]}
        for k, r in enumerate(results, start=1)
    ]  # fmt: skip
    return UnbalancedResult(
        name,
        max(r.iterations for r in results),
        max(r.control_iterations for r in results),
        history,
        max(r.mismatch_pu for r in results),
        frequencies.pop() if len(frequencies) == 1 else math.nan,
        results[0].vuf_limit_pct,
        tables,
        [f"island {k}: {w}" for k, r in enumerate(results, start=1) for w in r.warnings],
        list(dict.fromkeys(note for r in results for note in r.notes)),
        {"solve": sum(r.timings_s.get("solve", 0.0) for r in results)},
        totals,
        islands,
    )
