"""Profiles: a CSV of per-step values for element keys, read and validated against a case.

First column: the step label (any text: an hour, an ISO time). Every other column is
``<id>.<key>`` (nested keys with more dots, ``DG1.feeder.r_ohm``) and sets that key of
that element for that row; an empty cell keeps the case value.

Comments are whole lines starting with ``#`` before the header (where a file says where
its numbers come from); blank lines are skipped anywhere. After the header every
non-blank line is a step: a label starting with ``#`` is a label like any other, and a
comment line there is refused as a row of the wrong width, never dropped.
"""

from __future__ import annotations

import csv
import difflib
import math
from collections.abc import Sequence
from pathlib import Path

from mgflow.case import schema
from mgflow.case.model import Case, split_name, value_problem
from mgflow.case.reader import parse_number
from mgflow.case.steps import Step, apply_step, element_tables
from mgflow.case.text import read_text
from mgflow.errors import CaseError


def _numeric_key(table: str, key: str) -> bool:
    node = schema.table(table)
    for part in key.split("."):
        found = node.sub(part)
        if found is None:
            return False
        node = found
    return node.kind == schema.NUMBER


def read_profile(path: str | Path, case: Case, *, check_steps: bool = True) -> list[Step]:
    """The steps of a profile CSV, every cell checked (file, line, row label and column named).

    ``check_steps`` also validates the case each step makes; a batch leaves that to each
    scenario (an invalid one is recorded, not fatal)."""
    path = Path(path)
    source = str(path)
    rows = _records(read_text(path, "the profile", source))
    if len(rows) < 2:
        raise CaseError("a profile needs a header row and at least one step", source)
    header = [cell.strip() for cell in rows[0][1]]
    tables = element_tables(case)
    columns = _columns(header, tables, case, source)
    steps = []
    for number, cells in rows[1:]:
        label = cells[0].strip() or f"line {number}"
        if len(cells) != len(header):
            hint = " (a comment line goes before the header)" if label.startswith("#") else ""
            raise CaseError(
                f"line {number} has {len(cells)} cells, the header {len(header)}{hint}", source, "profile", label
            )
        values = []
        for (element, key, table), cell in zip(columns, cells[1:], strict=True):
            column = f"{element}.{key}"
            if not cell.strip():
                continue
            value = parse_number(cell)
            if value is None or not math.isfinite(value):
                what = "a number" if value is None else "a finite number"
                raise CaseError(f"line {number}: expected {what}, got {cell!r}", source, "profile", label, column)
            problem = value_problem(table, key, value)
            if problem:
                raise CaseError(f"line {number}: {problem}", source, "profile", label, column)
            values.append((element, key, value))
        steps.append(Step(label, tuple(values)))
    check_unique_labels(steps, source)
    if check_steps:
        for step in steps:
            apply_step(case, step, source)
    return steps


def _records(text: str) -> list[tuple[int, list[str]]]:
    """(line number, cells) of the header and of every step. One record a line: a
    profile's cells are numbers and labels, never multi-line text."""
    rows: list[tuple[int, list[str]]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or (not rows and line.lstrip().startswith("#")):
            continue
        rows.append((number, next(csv.reader([line]))))
    return rows


def check_unique_labels(steps: Sequence[Step], source: str) -> None:
    """Each step's label names it in the output and on resume: they must differ."""
    seen: dict[str, int] = {}
    for position, step in enumerate(steps, start=1):
        if step.label in seen:
            raise CaseError(
                f"step labels must be unique: {step.label!r} labels data rows {seen[step.label]} and {position}",
                source,
                "profile",
                step.label,
            )
        seen[step.label] = position


def _columns(header: list[str], tables: dict[str, str], case: Case, source: str) -> list[tuple[str, str, str]]:
    """(element, key, table) of every column after the label column."""
    if len(header) == 1 and ";" in header[0]:
        raise CaseError(
            f"the header {header[0]!r} is one column: columns are separated by commas, not ';'", source, "profile"
        )
    if len(header) < 2:
        raise CaseError("a profile needs a label column and at least one <id>.<key> column", source, "profile")
    label, _, label_key = header[0].partition(".")
    if label in tables and label_key:
        raise CaseError(
            f"the first column is the step label, but {header[0]!r} is an element key: put a label column "
            "(a time or a name for each step) first",
            source,
            "profile",
            None,
            header[0],
        )
    columns: list[tuple[str, str, str]] = []
    for k, column in enumerate(header[1:], start=1):
        if column in header[:k]:
            raise CaseError(f"column {column!r} appears twice", source, "profile", None, column)
        element, key = split_name(column, tables)
        if element not in tables:
            close = difflib.get_close_matches(element, list(tables), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise CaseError(
                f"column {column!r}: no element with id {element!r} in the case{hint}",
                source,
                "profile",
                None,
                column,
            )
        if not key or not _numeric_key(tables[element], key):
            close = difflib.get_close_matches(key, _numeric_keys(tables[element]), n=1)
            hint = f"; did you mean {element}.{close[0]}?" if close else " (see mgflow format)"
            raise CaseError(
                f"column {column!r}: {key!r} is not a numeric key of {tables[element]}{hint}",
                source,
                "profile",
                None,
                column,
            )
        columns.append((element, key, tables[element]))
    return columns


def _numeric_keys(table: str, node: schema.Key | None = None, prefix: str = "") -> list[str]:
    node = node or schema.table(table)
    found: list[str] = []
    for key in node.keys:
        if key.kind == schema.NUMBER:
            found.append(prefix + key.name)
        elif key.kind == schema.GROUP:
            found += _numeric_keys(table, key, f"{prefix}{key.name}.")
    return found
