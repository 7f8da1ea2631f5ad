"""The EOPF along a profile, against the case's own droop settings (the thesis's
"conventional droop" baseline)."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from mgflow.case.model import Case
from mgflow.case.reader import parse_number
from mgflow.case.steps import Step, apply_step, columns_of, element_tables, parametrized
from mgflow.errors import ConvergenceError
from mgflow.opf.model import PARAMETERS, OpfProblem, build
from mgflow.opf.optimize import OpfResult, objective_terms, optimize
from mgflow.opf.stability import StabilityCheck
from mgflow.pf.result import PowerFlowResult
from mgflow.pf.solve import solve
from mgflow.results import FileContent, KeyedTable, ResultMethods, to_json


@dataclass(frozen=True)
class ProfileRun(ResultMethods):
    """The EOPF and its baseline along a profile: ``rows`` are the rows of profile.csv
    (the ``steps`` table, keyed by step label), ``results`` the EOPF result of each step
    (None for a step an interrupted run had already finished)."""

    rows: list[dict[str, Any]]
    summary: Mapping[str, Any]
    inputs: list[str]  # the profile's columns
    results: list[OpfResult | None] = field(default_factory=list, repr=False)
    timings_s: Mapping[str, float] = field(default_factory=dict)

    @property
    def status(self) -> str:
        """completed (every step optimal) or some_failed."""
        return "completed" if self.summary["optimal"] == self.summary["steps"] else "some_failed"

    def tables(self) -> Mapping[str, KeyedTable]:
        return {"steps": KeyedTable.from_rows(self.rows, key="step")}

    def single(self) -> OpfResult:
        """The result of a run of one step, solved in this run, with its baseline (the
        ``baseline.`` columns of its row)."""
        if len(self.results) != 1 or self.results[0] is None:
            raise ValueError(
                f"a run of {len(self.results)} steps, or of one read back from a file, has no single result"
            )
        row = self.rows[0]
        return replace(
            self.results[0],
            baseline={k.removeprefix("baseline."): v for k, v in row.items() if k.startswith("baseline.")},
        )

    def to_dict(self) -> dict[str, Any]:
        """What ``mgflow opf --profile --json`` prints."""
        return {"summary": {"status": self.status, **self.summary}, "steps": self.rows}

    def files(self) -> Mapping[str, FileContent]:
        """summary.json; the rows stream to profile.csv as they are solved, which the
        command opens before the run (to resume it)."""
        return {"summary.json": to_json(self.to_dict()["summary"]) + "\n"}


def _operating_columns(
    case: Case, prefix: str, p: dict[str, float], q: dict[str, float], eta: dict[str, float | None], v: dict[str, float]
) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for dg in case.dgs:
        row[f"{prefix}{dg['id']}.p_kw"] = p[dg["id"]]
        row[f"{prefix}{dg['id']}.q_kvar"] = q[dg["id"]]
        row[f"{prefix}{dg['id']}.efficiency"] = eta[dg["id"]]
    for bus in case.opf_settings["pcc"]:
        row[f"{prefix}{bus}.v_pu"] = v[bus]
    known = {u: e for u, e in eta.items() if e}  # units with an efficiency curve
    p_out = sum(p[u] for u in known)
    p_in = sum(p[u] / e for u, e in known.items())
    row[f"{prefix}p_out_kw"] = p_out
    row[f"{prefix}p_in_kw"] = p_in
    row[f"{prefix}system_efficiency"] = p_out / p_in if p_in else None
    row[f"{prefix}worst_unit_efficiency"] = min(known.values(), default=None)
    row[f"{prefix}worst_pcc_v_pu"] = max(v.values(), key=lambda x: abs(x - 1.0))
    return row


_EOPF_SCALARS = ("status", "message", "objective", "f_eta", "f_v", "frequency_hz", "iterations", "solve_time_s")
_UNIT_DECISIONS = ("kp", "kq", "v_set_pu", "s_kva")
_BASELINE_SCALARS = ("baseline.status", "baseline.message", "baseline.f_eta", "baseline.f_v", "baseline.frequency_hz")


def profile_columns(case: Case, steps: Sequence[Step]) -> list[str]:
    """The header of a profile's rows, fixed before the first step so that rows can
    stream to a file: the keys of the rows below, in their order."""
    units = [dg["id"] for dg in case.dgs]
    zero = dict.fromkeys(units, 0.0)
    no_eta: dict[str, float | None] = dict.fromkeys(units)
    flat = dict.fromkeys(case.opf_settings["pcc"], 1.0)
    head = ["step", *columns_of(steps), *_EOPF_SCALARS]
    head += [f"{unit}.{key}" for unit in units for key in _UNIT_DECISIONS]
    head += list(_operating_columns(case, "", zero, zero, no_eta, flat))
    head += [*_BASELINE_SCALARS, *_operating_columns(case, "baseline.", zero, zero, no_eta, flat)]
    return [*head, "efficiency_gain_pct"]


def _eopf_row(case: Case, result: OpfResult) -> dict[str, Any]:
    values = (
        result.status,
        result.message,
        result.objective,
        result.f_eta,
        result.f_v,
        result.frequency_hz,
        result.solver.get("iterations"),
        result.solver.get("time_s"),
    )
    row: dict[str, Any] = dict(zip(_EOPF_SCALARS, values, strict=True))
    for d in result.dgs:
        for key in _UNIT_DECISIONS:
            row[f"{d['id']}.{key}"] = d[key]
    buses = {b["id"]: b["v_pu"] for b in result.buses}
    row |= _operating_columns(
        case,
        "",
        {d["id"]: d["p_kw"] for d in result.dgs},
        {d["id"]: d["q_kvar"] for d in result.dgs},
        {d["id"]: d["efficiency"] for d in result.dgs},
        {b: buses[b] for b in case.opf_settings["pcc"]},
    )
    return row


def _baseline_row(case: Case, pf: PowerFlowResult) -> dict[str, Any]:
    f_eta, f_v, eta, _ = objective_terms(case, pf)
    row: dict[str, Any] = dict(zip(_BASELINE_SCALARS, ("converged", "", f_eta, f_v, pf.frequency_hz), strict=True))
    row |= _operating_columns(
        case,
        "baseline.",
        {d["id"]: d["p_kw"] for d in pf.dgs},
        {d["id"]: d["q_kvar"] for d in pf.dgs},
        eta,
        {b: pf.buses[b]["v_pu"] for b in case.opf_settings["pcc"]},
    )
    return row


def run_profile(
    case: Case,
    steps: Sequence[Step],
    on_step: Callable[[int, str], None] | None = None,
    *,
    stability_check: bool = True,
    done: Mapping[str, dict[str, Any]] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> ProfileRun:
    """EOPF and baseline for every step; a failed step is recorded and the run goes on.
    ``done`` holds the rows of steps an interrupted run finished (read back from its
    file): they are kept, not solved again. ``on_row`` receives each new row as soon as
    it is complete (to stream it)."""
    start = time.perf_counter()
    reuse = parametrized(steps, PARAMETERS, element_tables(case))
    shared: OpfProblem | None = build(case) if reuse else None
    checker = StabilityCheck(case) if reuse and stability_check else None
    warm = None
    rows: list[dict[str, Any]] = []
    results: list[OpfResult | None] = []
    for index, step in enumerate(steps):
        if done and step.label in done:
            rows.append(typed_row(done[step.label]))
            results.append(None)
            warm = None  # the next solved step starts cold
            if on_step:
                on_step(index, step.label)
            continue
        step_case = apply_step(case, step)
        row: dict[str, Any] = {"step": step.label, **{f"{e}.{k}": v for e, k, v in step.values}}
        result = optimize(step_case, problem=shared, warm=warm, stability_check=stability_check, stability=checker)
        row |= _eopf_row(step_case, result)
        if result.optimal and shared is not None:
            warm = result.warm
        results.append(result)
        try:
            pf: PowerFlowResult | None = solve(step_case)
        except ConvergenceError as error:
            pf = None
            row |= {"baseline.status": "not converged", "baseline.message": str(error)}
        if pf is not None:
            row |= _baseline_row(step_case, pf)
        if result.optimal and pf is not None and row["system_efficiency"] and row["baseline.system_efficiency"]:
            row["efficiency_gain_pct"] = 100.0 * (row["system_efficiency"] - row["baseline.system_efficiency"])
        rows.append(row)
        if on_row:
            on_row(row)
        if on_step:
            on_step(index, step.label)
    elapsed = time.perf_counter() - start
    return ProfileRun(rows, _summary(rows, elapsed), list(columns_of(steps)), results, {"total": elapsed})


def typed_row(row: Mapping[str, str]) -> dict[str, Any]:
    """A row read back from a CSV: whole numbers as ints, other numbers as floats, empty
    cells as None, the rest as text."""
    typed: dict[str, Any] = {}
    for key, text in row.items():
        number = parse_number(text) if text else None
        if not text:
            typed[key] = None
        elif text.lstrip("-").isdigit():
            typed[key] = int(text)
        else:
            typed[key] = number if number is not None else text
    return typed


def _summary(rows: list[dict[str, Any]], elapsed_s: float) -> dict[str, Any]:
    failed = [
        {"step": r["step"], "status": r["status"], "message": r["message"]} for r in rows if r["status"] != "optimal"
    ]
    both = [r for r in rows if r["status"] == "optimal" and r.get("baseline.status") == "converged"]

    def overall(prefix: str) -> dict[str, Any]:
        p_out = sum(r[f"{prefix}p_out_kw"] for r in both)
        p_in = sum(r[f"{prefix}p_in_kw"] for r in both)
        worst_eta = [
            r[f"{prefix}worst_unit_efficiency"] for r in both if r[f"{prefix}worst_unit_efficiency"] is not None
        ]
        worst_v = [r[f"{prefix}worst_pcc_v_pu"] for r in both]
        return {
            "system_efficiency": p_out / p_in if p_in else None,
            "worst_unit_efficiency": min(worst_eta, default=None),
            "worst_pcc_v_pu": max(worst_v, key=lambda v: abs(v - 1.0), default=None),
            "f_eta_kw2": sum(r[f"{prefix}f_eta"] for r in both),
        }

    eopf, baseline = overall(""), overall("baseline.")
    gain = None
    if eopf["system_efficiency"] and baseline["system_efficiency"]:
        gain = 100.0 * (eopf["system_efficiency"] - baseline["system_efficiency"])
    return {
        "steps": len(rows),
        "optimal": sum(r["status"] == "optimal" for r in rows),
        "failed": failed,
        "compared_steps": len(both),
        "eopf": eopf,
        "baseline": baseline,
        "efficiency_gain_pct": gain,
        "time_s": elapsed_s,
    }


def optimal_cases(case: Case, steps: Sequence[Step], results: Sequence[OpfResult | None]) -> list[tuple[str, str]]:
    """(step label, YAML text) of the case of each optimal step with the EOPF's settings,
    ready for simulate and modes."""
    import yaml

    written = []
    for step, result in zip(steps, results, strict=True):
        if result is not None and result.optimal:
            data = apply_step(case, step).with_values(result.settings()).to_dict()
            header = f"# {case.name} with the EOPF's optimal settings (mgflow opf)\n"
            written.append((step.label, header + yaml.safe_dump(data, sort_keys=False)))
    return written
