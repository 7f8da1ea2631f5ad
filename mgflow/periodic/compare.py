"""``mgflow pss --compare-methods``: every method from the same start, side by side, as the
thesis's Tables 2.1-2.2 and 4.2-4.4 are for its own cases.

A method's time is its solve and its multipliers (the build, the compile and the
waveforms excluded: they are the same for all and paid once); relative to brute force, as
Table 2.2, with brute force's time projected to the tolerance from its contraction when
its cycles were capped. A method that refuses the case or fails is a row with its reason.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mgflow import defaults
from mgflow.case.model import Case
from mgflow.errors import CaseError, ConvergenceError
from mgflow.network import FloatArray
from mgflow.periodic.methods import METHODS
from mgflow.periodic.methods.bf import cycles_to
from mgflow.periodic.run import (
    DEFAULT_CAPS,
    DEFAULT_MAX_CYCLES,
    DEFAULT_TOL_PU,
    MapCaps,
    Prepared,
    prepare,
    pss,
    start_cycles,
)
from mgflow.results import FileContent, KeyedTable, ResultMethods, rows_csv, to_json


@dataclass(frozen=True)
class MethodRun:
    method: str
    converged: bool
    message: str  # why not, when not
    mismatch_history: tuple[float, ...]
    times_s: tuple[float, ...]  # since the method's start, at each mismatch
    cycles: float
    time_s: float  # solve and multipliers
    max_abs_multiplier: float | None
    projected_s: float | None = None  # brute force capped: its time to the tolerance at the rate seen
    x0: FloatArray | None = None  # the orbit's start, where it converged


@dataclass(frozen=True)
class Comparison(ResultMethods):
    case_name: str
    init: str
    tol: float
    runs: tuple[MethodRun, ...]
    pending: tuple[str, ...] = ()  # methods still to run (a comparison written as it goes)
    timings_s: Mapping[str, float] = field(default_factory=dict)  # total: the comparison's wall time so far

    @property
    def status(self) -> str:
        if self.pending:
            return "running"
        return "completed" if all(run.converged for run in self.runs) else "some_failed"

    def brute_force_s(self) -> float | None:
        """Brute force's time to the tolerance, measured or projected."""
        run = next((r for r in self.runs if r.method == "bf"), None)
        if run is None:
            return None
        return run.time_s if run.converged else run.projected_s

    def fastest(self, every_multiplier: bool = False) -> str | None:
        """The fastest method to the tolerance that gives Floquet multipliers (the leading
        ones, as newton-krylov; or every one, forming Phi)."""
        timed = [
            r
            for r in self.runs
            if r.converged
            and r.max_abs_multiplier is not None
            and not (every_multiplier and r.method == "newton-krylov")
        ]
        return min(timed, key=lambda r: r.time_s).method if timed else None

    def gap_to_newton_krylov(self, run: MethodRun) -> float | None:
        """max |x0 - x0 of newton-krylov|, p.u., where both converged."""
        nk = next((r for r in self.runs if r.method == "newton-krylov"), None)
        if nk is None or nk.x0 is None or run.x0 is None:
            return None
        return float(np.max(np.abs(run.x0 - nk.x0)))

    def tables(self) -> dict[str, KeyedTable]:
        bf_s = self.brute_force_s()
        rows: list[dict[str, Any]] = [
            {
                "id": run.method,
                "converged": run.converged,
                "iterations": len(run.mismatch_history) - 1 if run.mismatch_history else None,
                "final_mismatch_pu": run.mismatch_history[-1] if run.mismatch_history else float("nan"),
                "cycles": run.cycles,
                "time_s": run.time_s,
                "relative_to_bf": (bf_s / run.time_s) if bf_s and run.time_s > 0 and run.converged else float("nan"),
                "max_abs_mu": run.max_abs_multiplier if run.max_abs_multiplier is not None else float("nan"),
                "orbit_gap_pu": self.gap_to_newton_krylov(run),
                "message": run.message,
            }
            for run in self.runs
        ]
        return {"methods": KeyedTable.from_rows(rows)}

    def history_rows(self) -> list[dict[str, Any]]:
        """methods.csv: one row per mismatch of each method."""
        return [
            {"method": run.method, "iteration": k, "mismatch_pu": m, "time_s": t}
            for run in self.runs
            for k, (m, t) in enumerate(zip(run.mismatch_history, run.times_s, strict=True))
        ]

    def files(self) -> Mapping[str, FileContent]:
        """methods.json and methods.csv (``history_rows``)."""
        names = ["method", "iteration", "mismatch_pu", "time_s"]
        return {"methods.json": to_json(self.to_dict()), "methods.csv": rows_csv(self.history_rows(), names, "\n")}

    def to_dict(self) -> dict[str, Any]:
        return {
            "case": self.case_name,
            "init": self.init,
            "tol": self.tol,
            "status": self.status,
            "pending": list(self.pending),
            "fastest_with_multipliers": self.fastest(),
            "fastest_with_every_multiplier": self.fastest(every_multiplier=True),
            "brute_force_s": self.brute_force_s(),
            "methods": {
                run.method: {
                    "converged": run.converged,
                    "message": run.message,
                    "iterations": len(run.mismatch_history) - 1,
                    "mismatch_history": list(run.mismatch_history),
                    "times_s": list(run.times_s),
                    "cycles": run.cycles,
                    "time_s": run.time_s,
                    "max_abs_mu": run.max_abs_multiplier,
                    "projected_s": run.projected_s,
                    "orbit_gap_pu": self.gap_to_newton_krylov(run),
                }
                for run in self.runs
            },
        }


def compare_methods(
    case: Case,
    init: str = defaults.PSS_INIT,
    tol: float = DEFAULT_TOL_PU,  # pss's, so that --compare-methods and a plain run meet one tolerance
    max_iter: int = defaults.PSS_MAX_ITER,
    workers: int | None = None,
    scheduler: str | None = None,
    max_cycles: int = DEFAULT_MAX_CYCLES,
    methods: tuple[str, ...] = tuple(METHODS),
    on_run: Callable[[Comparison], None] | None = None,
    caps: MapCaps = DEFAULT_CAPS,
) -> Comparison:
    """Every method of ``methods`` from ``init`` to ``tol``; a failure is a row, not an
    error. ``on_run`` sees the comparison so far after each method (the rest pending).
    A start or a case the period map refuses (``pss``'s bounds, overmodulation) raises
    CaseError before any method runs."""
    start = time.perf_counter()
    start_cycles(init, max_cycles)
    prepared = prepare(case, caps=caps)  # one map for every method: a solve leaves it as it was
    runs: list[MethodRun] = []
    for k, name in enumerate(methods):
        runs.append(_run(prepared, name, init, tol, max_iter, workers, scheduler, max_cycles, caps))
        if on_run is not None:
            elapsed = {"total": time.perf_counter() - start}
            on_run(Comparison(case.name, init, tol, tuple(runs), tuple(methods[k + 1 :]), elapsed))
    return Comparison(case.name, init, tol, tuple(runs), timings_s={"total": time.perf_counter() - start})


def _run(
    prepared: Prepared,
    method: str,
    init: str,
    tol: float,
    max_iter: int,
    workers: int | None,
    scheduler: str | None,
    max_cycles: int,
    caps: MapCaps,
) -> MethodRun:
    try:
        result = pss(
            prepared,
            init,
            tol,
            max_iter,
            method=method,
            workers=workers,
            scheduler=scheduler,
            max_cycles=max_cycles,
            caps=caps,
        )
    except ConvergenceError as exc:
        history = tuple(exc.mismatch_history)
        projected = None
        if method == "bf" and history:
            more = cycles_to(tol, list(history))
            projected = None if more is None else exc.elapsed_s * (len(history) + more) / len(history)
        return MethodRun(method, False, str(exc), history, tuple(exc.times_s), 0.0, exc.elapsed_s, None, projected)
    except CaseError as exc:  # the method refuses the case (end without half-wave symmetry)
        return MethodRun(method, False, str(exc), (), (), 0.0, 0.0, None)
    timings = result.timings_s
    return MethodRun(
        method,
        True,
        "",
        result.mismatch_history,
        result.mismatch_times_s,
        result.cycles,
        timings["solve"] + timings["floquet"],
        result.max_abs_multiplier,
        x0=result.x0,
    )
