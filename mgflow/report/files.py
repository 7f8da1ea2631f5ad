"""JSON and CSV output of results."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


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


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    columns: list[str] = []
    for row in rows:
        columns += [key for key in row if key not in columns]
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def write_tables(directory: Path, data: Mapping[str, Any], tables: Sequence[str], json_name: str) -> list[Path]:
    """``data`` as ``json_name`` plus one CSV per list-of-rows entry named in ``tables``."""
    directory.mkdir(parents=True, exist_ok=True)
    written = [directory / json_name]
    written[0].write_text(to_json(data) + "\n", encoding="utf-8")
    for name in tables:
        rows = data.get(name)
        if rows:
            path = directory / f"{name}.csv"
            write_csv(path, rows)
            written.append(path)
    return written
