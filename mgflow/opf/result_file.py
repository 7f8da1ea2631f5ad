"""An EOPF result file read back for ``mgflow check``: its own shape is checked first, so
that a tampered or truncated file is blamed on itself (table, row, key), and a result
of another case is named as such, before anything is recomputed. Only what the check
recomputes is read (settings, operating point, objective); limits such as ``s_max_kva``
are the case's, so the result's copies are not read at all."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from mgflow.case.model import Case
from mgflow.case.text import read_text
from mgflow.errors import CaseError

_UNIT_KEYS = ("kp", "kq", "v_set_pu", "p_kw", "q_kvar")
_BUS_KEYS = ("v_pu", "angle_deg")


def load_result(path: Path, case: Case) -> dict[str, Any]:
    source = str(path)
    try:
        data = json.loads(read_text(path, "the result file", source))
    except ValueError as exc:
        raise CaseError(f"not valid JSON: {exc}", source) from None
    except RecursionError:  # the decoder recurses once a level: [[[[... 100 000 deep
        raise CaseError("JSON nested too deeply to read (an EOPF result is two levels deep)", source) from None
    if not isinstance(data, dict):
        raise CaseError("an EOPF result is a JSON object (mgflow opf --json or --out result.json)", source)
    missing = [key for key in ("dgs", "buses", "objective", "frequency_hz") if key not in data]
    if missing:
        raise CaseError(f"not an EOPF result (missing {', '.join(missing)})", source)
    for key in ("objective", "frequency_hz"):
        _number(data[key], source, None, None, key)
    units = _rows(data, "dgs", _UNIT_KEYS, source)
    buses = _rows(data, "buses", _BUS_KEYS, source)
    case_units = [dg["id"] for dg in case.dgs]
    case_buses = {bus["id"] for bus in case.buses} | {f"{dg['id']}.c" for dg in case.dgs if dg.get("feeder")}
    unknown = [row["id"] for row in units if row["id"] not in case_units]
    unknown += [row["id"] for row in buses if row["id"] not in case_buses]
    if unknown:
        raise CaseError(
            f"the result names {', '.join(map(repr, unknown[:5]))}, which the case {case.source} does not have: "
            "a result of another case?",
            source,
        )
    # every node is compared with the Newton solution: a result without some is not checked
    for table, what, rows, expected in (
        ("dgs", "units", units, case_units),
        ("buses", "nodes", buses, sorted(case_buses)),
    ):
        absent = [element for element in expected if element not in {row["id"] for row in rows}]
        if absent:
            raise CaseError(f"the result has no row for the case's {what} {', '.join(absent)}", source, table)
    return data


def _rows(data: dict[str, Any], table: str, keys: tuple[str, ...], source: str) -> list[dict[str, Any]]:
    rows = data[table]
    if not isinstance(rows, list) or not rows:
        raise CaseError("expected a non-empty list of rows", source, table)
    seen: set[str] = set()
    for position, row in enumerate(rows, start=1):
        if not isinstance(row, dict) or not isinstance(row.get("id"), str):
            raise CaseError("expected a row with a text id", source, table, f"#{position}", "id")
        if row["id"] in seen:
            raise CaseError("this id has two rows", source, table, row["id"], "id")
        seen.add(row["id"])
        for key in keys:
            if key not in row:
                raise CaseError("missing", source, table, row["id"], key)
            _number(row[key], source, table, row["id"], key)
    return rows


def _number(value: Any, source: str, table: str | None, row: str | None, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CaseError(f"expected a finite number, got {value!r}", source, table, row, key)
    return float(value)
