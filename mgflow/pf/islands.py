"""Networks that fall into several energised islands: one synchronous network each.

Each island is solved as a case of its own, with its own reference (its slack or, in an
islanded microgrid, its own grid-forming units and frequency), and the results are put
back together in the case's row order with one entry per island in ``islands``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from mgflow.case.model import Case
from mgflow.errors import CaseError
from mgflow.kinds import UNIT_KINDS
from mgflow.pf.result import CONVERGED, ROUNDING_FLOOR, TABLES, PowerFlowResult
from mgflow.results import KeyedTable


def split_islands(case: Case) -> list[Case]:
    """One case per island; ``[case]`` when the network is connected."""
    parts = case.islands
    if len(parts) < 2:
        return [case]
    data = case.data  # read only: ``edited`` copies each island's rows (a thawed copy first: 0.3 s on 82k buses)
    secondary = data.get("secondary")
    cases = []
    for number, part in enumerate(parts, start=1):
        buses = set(part)
        sub: dict[str, Any] = {key: value for key, value in data.items() if key not in ("opf", "secondary")}
        sub["name"] = f"{case.name} island {number}"
        sub["buses"] = [row for row in data["buses"] if row["id"] in buses]
        sub["lines"] = [row for row in data.get("lines") or [] if row["from"] in buses]
        for table in ("loads", "sources", "dgs"):
            sub[table] = [row for row in data.get(table) or [] if row["bus"] in buses]
        if secondary is not None and secondary["frequency"]["bus"] in buses:
            sub["secondary"] = secondary
        elif any(UNIT_KINDS[dg["control"]].restored for dg in sub["dgs"]):
            raise CaseError(
                f"island {number} (buses {_shown(part)}) has units under secondary control but the secondary's "
                f"frequency bus {secondary['frequency']['bus'] if secondary else '?'} is in another island",
                case.source,
                "secondary",
            )
        cases.append(case.edited(sub))
    return cases


def _shown(part: Sequence[str]) -> str:
    return ", ".join(part[:8]) + (" ..." if len(part) > 8 else "")


def merge(case: Case, parts: Sequence[Case], results: Sequence[PowerFlowResult]) -> PowerFlowResult:
    """The islands' results as one result of ``case``, rows in the case's order."""
    columns = {name: _concatenate([r.solution[name].columns for r in results], _order(case, name)) for name in TABLES}
    totals = {key: float(sum(r.totals[key] for r in results)) for key in results[0].totals}
    frequencies = {round(r.frequency_hz, 12) for r in results}
    longest = max(len(r.mismatch_history) for r in results)
    history = [max(r.mismatch_history[min(k, len(r.mismatch_history) - 1)] for r in results) for k in range(longest)]
    warnings = [f"island {k}: {w}" for k, r in enumerate(results, start=1) for w in r.warnings]
    secondary = next((r.secondary for r in results if r.secondary is not None), None)
    timings: dict[str, float] = {}
    for r in results:
        for key, value in r.timings_s.items():
            timings[key] = timings.get(key, 0.0) + value
    summary = [
        {
            "island": k,
            "buses": len(part.buses),
            "first_bus": part.buses[0]["id"],
            "frequency_hz": r.frequency_hz,
            "iterations": r.iterations,
            "generation_kw": r.totals["generation_kw"],
            "load_kw": r.totals["load_kw"],
        }
        for k, (part, r) in enumerate(zip(parts, results, strict=True), start=1)
    ]
    return PowerFlowResult(
        case_name=case.name,
        status=CONVERGED if all(r.converged for r in results) else ROUNDING_FLOOR,
        iterations=max(r.iterations for r in results),
        mismatch_history=history,
        tolerance=results[0].tolerance,
        frequency_hz=results[0].frequency_hz if len(frequencies) == 1 else float("nan"),
        solution={name: KeyedTable(table) for name, table in columns.items()},
        totals=totals,
        secondary=secondary,
        warnings=warnings,
        timings_s=timings,
        state=None,
        islands=summary,
    )


def _order(case: Case, table: str) -> Callable[[Sequence[Any]], list[int]]:
    if table == "buses":
        wanted = [row["id"] for row in case.buses]
    elif table == "feeders":
        wanted = [row["id"] for row in case.dgs if row.get("feeder")]
    else:
        wanted = [row["id"] for row in case.table(table)]
    rank = {element_id: k for k, element_id in enumerate(wanted)}

    def order(ids: Sequence[Any]) -> list[int]:
        # internal unit nodes and anything unnamed keep their place after the case's rows
        return sorted(range(len(ids)), key=lambda k: rank.get(ids[k], len(rank) + k))

    return order


def _concatenate(parts: Sequence[Mapping[str, Any]], order: Callable[[Sequence[Any]], list[int]]) -> dict[str, Any]:
    names = [name for name in parts[0] if all(name in p for p in parts)]
    for p in parts:
        names += [name for name in p if name not in names]
    merged: dict[str, Any] = {}
    for name in names:
        pieces = [np.asarray(p[name], dtype=object) if name in p else np.full(len(p["id"]), np.nan) for p in parts]
        merged[name] = np.concatenate(pieces) if pieces else np.zeros(0)
    permutation = order(list(merged["id"]))
    return {name: _typed(values[permutation]) for name, values in merged.items()}


def _typed(values: np.ndarray) -> np.ndarray:
    """Numeric columns back to floats (they were joined as objects); ids stay text. Tested
    by the types present, not value by value (an 82k-bus result's columns)."""
    if all(issubclass(t, (int, float, np.number)) and not issubclass(t, bool) for t in set(map(type, values))):
        return values.astype(float)
    return values
