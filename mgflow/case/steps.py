"""The steps of a profile or a batch: values for element keys, applied to a case. Below
the EOPF and the studies, which both take steps (``mgflow.studies.profile`` reads them)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from mgflow.case import schema
from mgflow.case.model import Case
from mgflow.errors import CaseError


@dataclass(frozen=True)
class Step:
    label: str
    values: tuple[tuple[str, str, float], ...]  # (element id, key, value)


def element_tables(case: Case) -> dict[str, str]:
    return {row["id"]: table for table in schema.ID_TABLES for row in case.table(table)}


def apply_step(case: Case, step: Step, source: str = "profile") -> Case:
    try:
        return case.with_values(step.values)
    except CaseError as error:
        column = f"{error.row}.{error.key}" if error.row and error.key else error.key
        raise CaseError(
            f"this step makes the case invalid: {error.message}", source, "profile", step.label, column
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
