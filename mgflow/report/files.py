"""JSON and CSV output of results."""

from __future__ import annotations

import csv
from collections.abc import Callable, Mapping, Sequence
from typing import IO, Any

from mgflow.report.output import OutputDir
from mgflow.results import to_json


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
