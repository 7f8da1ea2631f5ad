"""``mgflow sweep`` as a function: the loading factors checked, the sweep (and its droop
comparison), the first limit crossed, the loadability limit past it; the command only
parses, prints and writes."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from mgflow import defaults
from mgflow.bounds import SWEEP_POINTS
from mgflow.case.model import Case
from mgflow.errors import CaseError, ConvergenceError
from mgflow.results import FileContent, KeyedTable, ResultMethods, rows_csv, to_json
from mgflow.studies.continuation import Loadability, loadability_after
from mgflow.studies.sweep import (
    SweepPoint,
    Violation,
    difference_row,
    droop_only,
    first_violations,
    point_row,
    sweep,
)


def parse_lambdas(text: str, max_points: int = SWEEP_POINTS.default) -> list[float]:
    """START:STOP:STEP as the list of loading factors, every bound checked."""
    parts = text.split(":")
    try:
        start, stop, step = (float(v) for v in parts)
    except ValueError:
        raise CaseError(f"--lambda: expected START:STOP:STEP, e.g. 0:1:0.05, got {text!r}") from None
    if not all(math.isfinite(v) for v in (start, stop, step)):
        raise CaseError(f"--lambda: START, STOP and STEP must be finite numbers, got {text!r}")
    if step <= 0 or stop < start:
        raise CaseError(f"--lambda: STEP must be > 0 and STOP >= START, got {text!r}")
    if start < -1.0:
        raise CaseError(
            f"--lambda: START {start:g} is below -1: P = P0 (1 + lambda) would turn the loads into generators"
        )
    span = (stop - start) / step  # inf for a step of 1e-320, which floor refuses
    count = math.floor(span + 1e-9) + 1 if math.isfinite(span) else math.inf
    SWEEP_POINTS.check(count, f"--lambda {text}", "a larger STEP", max_points)
    return [start + k * step for k in range(int(count))]


@dataclass(frozen=True)
class SweepStudy(ResultMethods):
    """A sweep: its points (``points["case"]``, or ``"hierarchical"`` and ``"droop"``), the
    first limit each kind of element crosses, and the loadability limit where asked for.
    The ``points`` table (the rows of sweep.csv) is keyed by lambda."""

    case: Case
    lambdas: list[float]
    points: Mapping[str, list[SweepPoint]]
    violations: list[Violation]
    limit: Loadability | None = None
    limit_error: str | None = None  # why --to-limit found no nose
    timings_s: Mapping[str, float] = field(default_factory=dict)

    @property
    def main(self) -> list[SweepPoint]:
        return next(iter(self.points.values()))

    @property
    def status(self) -> str:
        """completed, or limit_not_found when --to-limit found no nose."""
        return "completed" if self.limit_error is None else "limit_not_found"

    def tables(self) -> Mapping[str, KeyedTable]:
        tables = {"points": KeyedTable.from_rows([point_row(p) for p in self.main], key="lambda")}
        if "droop" in self.points:
            tables["droop_points"] = KeyedTable.from_rows([point_row(p) for p in self.points["droop"]], key="lambda")
            pairs = zip(self.points["hierarchical"], self.points["droop"], strict=True)
            tables["compare"] = KeyedTable.from_rows([difference_row(a, b) for a, b in pairs], key="lambda")
        return tables

    def summary(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "status": self.status,
            "points": len(self.lambdas),
            "converged": sum(p.converged for p in self.main),
            "violations": [vars(v) for v in self.violations],
        }
        if self.limit is not None:
            data["lambda_max"] = self.limit.lambda_max
        if self.limit_error is not None:
            data["limit_not_found"] = self.limit_error
        data["timings_s"] = dict(self.timings_s)
        return data

    def to_dict(self) -> dict[str, Any]:
        """What ``mgflow sweep --json`` prints."""
        return {"summary": self.summary(), "points": self.tables()["points"].records()}

    def files(self) -> Mapping[str, FileContent]:
        """sweep.csv; with the droop comparison sweep_droop.csv and compare.csv; with the
        loadability limit pv.csv (|V| of every bus); summary.json."""
        tables = self.tables()
        files: dict[str, FileContent] = {"sweep.csv": rows_csv(tables["points"].records())}
        if "droop_points" in tables:
            files["sweep_droop.csv"] = rows_csv(tables["droop_points"].records())
            files["compare.csv"] = rows_csv(tables["compare"].records())
        if self.limit is not None:
            files["pv.csv"] = rows_csv(self.limit.rows([b["id"] for b in self.case.buses]))
        files["summary.json"] = to_json(self.summary()) + "\n"
        return files


def run_sweep_study(
    case: Case,
    lambdas: Sequence[float],
    load_ids: Sequence[str] | None,
    *,
    compare: bool = False,
    to_limit: bool = False,
    tol: float = defaults.PF_TOL_PU,
    on_point: Callable[[str, int, SweepPoint], None] | None = None,
) -> SweepStudy:
    if load_ids is not None and not load_ids:
        raise CaseError("--load: no load id given (ids separated by commas)", case.source, "loads")
    start = time.perf_counter()
    cases = {"hierarchical": case, "droop": droop_only(case)} if compare else {"case": case}
    points: dict[str, list[SweepPoint]] = {}
    for label, which in cases.items():

        def progress(index: int, point: SweepPoint, label: str = label) -> None:
            if on_point:
                on_point(label, index, point)

        points[label] = sweep(which, list(lambdas), load_ids, tol=tol, on_point=progress)
    swept = time.perf_counter()
    main = next(iter(points.values()))
    limit, limit_error = None, None
    if to_limit:
        try:
            limit = loadability_after(case, load_ids, main)
        except ConvergenceError as error:
            limit_error = str(error)
    return SweepStudy(
        case,
        list(lambdas),
        points,
        first_violations(case, main),
        limit,
        limit_error,
        {"sweep": swept - start, "limit": time.perf_counter() - swept},
    )
