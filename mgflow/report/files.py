"""JSON and CSV output of results."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Mapping, Sequence
from typing import IO, Any

import numpy as np

from mgflow.report.output import OutputDir


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def _null_non_finite(value: Any) -> Any:
    """JSON has no NaN or infinity (a diverged iteration has them): write null."""
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: _null_non_finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_null_non_finite(v) for v in value]
    return value


def to_json(data: Mapping[str, Any]) -> str:
    return json.dumps(_null_non_finite(data), indent=2, default=_plain, allow_nan=False)


def csv_writer(rows: Sequence[Mapping[str, Any]]) -> Callable[[IO[Any]], None]:
    """What writes ``rows`` (dicts; the header is the union of their keys) as CSV."""
    columns: list[str] = []
    for row in rows:
        columns += [key for key in row if key not in columns]

    def write(handle: IO[Any]) -> None:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)

    return write


def write_tables(out: OutputDir, data: Mapping[str, Any], tables: Sequence[str], json_name: str) -> None:
    """``data`` as ``json_name`` plus one CSV per list-of-rows entry named in ``tables``."""
    out.write_text(json_name, to_json(data) + "\n")
    for name in tables:
        rows = data.get(name)
        if rows:
            out.write(f"{name}.csv", csv_writer(rows))
