"""Profiles: a CSV of per-step values for element keys, read and validated against a case.

First column: the step label (any text: an hour, an ISO time). Every other column is
``<id>.<key>`` (nested keys with more dots, ``DG1.feeder.r_ohm``) and sets that key of
that element for that row; an empty cell keeps the case value.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from mgflow.case import schema
from mgflow.case.model import Case
from mgflow.errors import CaseError

# Keys whose value is a power drawn by a load: a negative value is a typo, not a generator.
_NON_NEGATIVE = {("loads", "p_kw"), ("loads", "q_kvar")}


@dataclass(frozen=True)
class Step:
    label: str
    values: tuple[tuple[str, str, float], ...]  # (element id, key, value)


def element_tables(case: Case) -> dict[str, str]:
    return {row["id"]: table for table in schema.ID_TABLES for row in case.table(table)}


def _numeric_key(table: str, key: str) -> bool:
    node = schema.table(table)
    for part in key.split("."):
        found = node.sub(part)
        if found is None:
            return False
        node = found
    return node.kind == schema.NUMBER


def read_profile(path: str | Path, case: Case, *, check_steps: bool = True) -> list[Step]:
    """The steps of a profile CSV, every cell checked (file, row label and column named).

    ``check_steps`` also validates the case each step makes; a batch leaves that to each
    scenario (an invalid one is recorded, not fatal)."""
    path = Path(path)
    source = str(path)
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = [row for row in csv.reader(handle) if row and not row[0].lstrip().startswith("#")]
    except OSError as exc:
        raise CaseError(f"cannot read the profile: {exc.strerror or exc}", source) from None
    if len(rows) < 2:
        raise CaseError("a profile needs a header row and at least one step", source)
    header = [cell.strip() for cell in rows[0]]
    tables = element_tables(case)
    columns: list[tuple[str, str, str]] = []
    for column in header[1:]:
        element, _, key = column.partition(".")
        if element not in tables:
            raise CaseError(
                f"column {column!r}: no element with id {element!r} in the case", source, "profile", None, column
            )
        if not key or not _numeric_key(tables[element], key):
            raise CaseError(
                f"column {column!r}: {key!r} is not a numeric key of {tables[element]} (see mgflow format)",
                source,
                "profile",
                None,
                column,
            )
        columns.append((element, key, tables[element]))
    steps = []
    for number, cells in enumerate(rows[1:], start=2):
        label = cells[0].strip() or f"line {number}"
        if len(cells) != len(header):
            raise CaseError(f"line {number} has {len(cells)} cells, the header {len(header)}", source, "profile", label)
        values = []
        for (element, key, table), cell in zip(columns, cells[1:], strict=True):
            column = f"{element}.{key}"
            if not cell.strip():
                continue
            try:
                value = float(cell)
            except ValueError:
                raise CaseError(f"expected a number, got {cell!r}", source, "profile", label, column) from None
            if not math.isfinite(value):
                raise CaseError(f"expected a finite number, got {cell!r}", source, "profile", label, column)
            if (table, key) in _NON_NEGATIVE and value < 0:
                raise CaseError(f"a load cannot be negative, got {value:g}", source, "profile", label, column)
            values.append((element, key, value))
        steps.append(Step(label, tuple(values)))
    if check_steps:
        for step in steps:
            apply_step(case, step, source)
    return steps


def apply_step(case: Case, step: Step, source: str = "profile") -> Case:
    try:
        return case.with_values(step.values)
    except CaseError as error:
        raise CaseError(
            f"this step makes the case invalid: {error.message}", source, "profile", step.label, error.key
        ) from None


def parametrized(steps: Sequence[Step], keys: set[tuple[str, str]], tables: dict[str, str]) -> bool:
    """Whether every value of every step sets one of ``keys`` ((table, key) pairs)."""
    return all((tables[element], key) in keys for step in steps for element, key, _ in step.values)


def columns_of(steps: Sequence[Step]) -> Iterator[str]:
    seen: dict[str, None] = {}
    for step in steps:
        for element, key, _ in step.values:
            seen.setdefault(f"{element}.{key}")
    yield from seen
