"""Batches of scenarios (rows of a profile-format CSV), each a power flow or an EOPF, on
this process, on local worker processes or on a Dask distributed cluster.

Every scenario starts from the case and a flat start, so its numbers do not depend on
the executor or on the order of completion. Rows are appended to the output CSV as
chunks finish; ``resume`` skips scenarios already in the file. A scenario that fails
(invalid values, no convergence, infeasible, any error) is a row with its status and
message; the batch goes on.
"""

from __future__ import annotations

import csv
import itertools
import os
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mgflow import defaults
from mgflow.case.model import Case
from mgflow.case.steps import Step, apply_step, element_tables, parametrized
from mgflow.cluster import check_scheduler_address, connect, exit_with_parent
from mgflow.errors import CaseError, ConvergenceError, EnvironmentFaultError
from mgflow.results import KeyedTable, ResultMethods
from mgflow.streamed import check_writable, locked_csv, read_finished, refuse_special, row_writes

if TYPE_CHECKING:
    import pandas as pd

CHUNK = 50  # scenarios per task: enough to hide the cost of sending one


def columns(case: Case, opf: bool) -> list[str]:
    """The output header, fixed by the case so that rows can stream."""
    nodes = [b["id"] for b in case.buses] + [f"{dg['id']}.c" for dg in case.dgs if dg.get("feeder")]
    head = ["scenario", "status", "message"]
    if opf:
        head += ["objective", "f_eta", "f_v", "frequency_hz"]
        head += [f"{dg['id']}.{k}" for dg in case.dgs for k in ("kp", "kq", "v_set_pu", "p_kw", "q_kvar", "s_kva")]
        return head + [f"{n}.v_pu" for n in nodes]
    head += ["iterations", "frequency_hz", "loss_kw"]
    head += [f"{n}.{k}" for n in nodes for k in ("v_pu", "angle_deg")]
    return head + [f"{dg['id']}.{k}" for dg in case.dgs for k in ("p_kw", "q_kvar")]


_SHARED_NLP: list[Any] = []  # [(case, its NLP)]: built once per process, re-solved per scenario


def _shared_nlp(case: Case, step: Step) -> tuple[Any, Any]:
    """The EOPF's NLP of ``case`` and the stability check of its optima, when the scenario
    sets only what they take as parameters (loads and capacities, as a profile does); else
    (None, None): the scenario builds its own."""
    from mgflow.opf.model import PARAMETERS, build

    if not parametrized([step], PARAMETERS, element_tables(case)):
        return None, None
    if not _SHARED_NLP or _SHARED_NLP[0][0] is not case:
        from mgflow.opf.stability import StabilityCheck

        _SHARED_NLP[:] = [(case, build(case), StabilityCheck(case))]
    _, problem, stability = _SHARED_NLP[0]
    return problem, stability


def evaluate(case: Case, step: Step, opf: bool) -> dict[str, Any]:
    """One scenario's row; never raises."""
    row: dict[str, Any] = {"scenario": step.label}
    try:
        scenario = apply_step(case, step)
        if opf:
            from mgflow.opf.optimize import optimize

            problem, stability = _shared_nlp(case, step)
            result = optimize(scenario, problem=problem, stability=stability)
            row |= {"status": result.status, "message": result.message, "objective": result.objective}
            row |= {"f_eta": result.f_eta, "f_v": result.f_v, "frequency_hz": result.frequency_hz}
            for d in result.dgs:
                row |= {f"{d['id']}.{k}": d[k] for k in ("kp", "kq", "v_set_pu", "p_kw", "q_kvar", "s_kva")}
            row |= {f"{b['id']}.v_pu": b["v_pu"] for b in result.buses}
            return row
        from mgflow.pf.solve import solve

        pf = solve(scenario)
        row |= {"status": "converged", "message": "", "iterations": pf.iterations}
        row |= {"frequency_hz": pf.frequency_hz, "loss_kw": pf.loss_kw}
        for b in pf.buses:
            row |= {f"{b['id']}.v_pu": b["v_pu"], f"{b['id']}.angle_deg": b["angle_deg"]}
        row |= {f"{d['id']}.{k}": d[k] for d in pf.dgs for k in ("p_kw", "q_kvar")}
    except CaseError as error:
        row |= {"status": "invalid", "message": str(error)}
    except ConvergenceError as error:
        row |= {"status": "not converged", "message": str(error)}
    except Exception as error:  # a bug must not end a batch of thousands: record it
        last = traceback.extract_tb(error.__traceback__)[-1]
        row |= {"status": "error", "message": f"{type(error).__name__}: {error} ({last.filename}:{last.lineno})"}
    return row


# ---- workers: the case travels once per worker, as plain data -------------------------
_WORKER_CASE: Case | None = None
_WORKER_DATA: object = None  # the data _WORKER_CASE was built from


def _init_worker(case_data: dict[str, Any], source: str, parent_pid: int | None = None) -> None:
    global _WORKER_CASE, _WORKER_DATA
    _WORKER_CASE, _WORKER_DATA = Case.from_dict(case_data, source), case_data
    if parent_pid is not None:
        threading.Thread(target=exit_with_parent, args=(parent_pid,), daemon=True).start()


def _run_chunk(steps: Sequence[Step], opf: bool) -> list[dict[str, Any]]:
    if _WORKER_CASE is None:
        raise EnvironmentFaultError("a batch worker was started without its case")
    return [evaluate(_WORKER_CASE, step, opf) for step in steps]


def _run_chunk_with(case_data: dict[str, Any], source: str, steps: Sequence[Step], opf: bool) -> list[dict[str, Any]]:
    """For Dask: the case comes as a scattered argument, cached per worker process."""
    if _WORKER_DATA is not case_data:  # a scattered object is the same object on a worker
        _init_worker(case_data, source)
    return _run_chunk(steps, opf)


def _chunks(steps: Sequence[Step], size: int) -> Iterator[list[Step]]:
    for start in range(0, len(steps), size):
        yield list(steps[start : start + size])


@dataclass(frozen=True)
class BatchSummary(ResultMethods):
    """What a batch did; its rows are in ``output`` (``to_frames()["scenarios"]`` reads
    them back, keyed by scenario)."""

    total: int
    skipped: int  # already in the output file (resume)
    done: int
    failed: Mapping[str, int]  # status -> count in the output file, other than converged/optimal
    output: Path
    timings_s: Mapping[str, float] = field(default_factory=dict)

    @property
    def status(self) -> str:
        """completed (every scenario solved) or some_failed."""
        return "some_failed" if sum(self.failed.values()) else "completed"

    def tables(self) -> Mapping[str, KeyedTable]:
        return {}

    def to_dict(self) -> dict[str, Any]:
        """What ``mgflow batch --json`` prints."""
        return {
            "status": self.status,
            "scenarios": self.total,
            "solved_now": self.done,
            "already_done": self.skipped,
            "failed": dict(self.failed),
            "output": str(self.output),
            "timings_s": dict(self.timings_s),
        }

    def to_frames(self) -> dict[str, pd.DataFrame]:
        import pandas as pd

        return {"scenarios": pd.read_csv(self.output, dtype={"scenario": str}).set_index("scenario")}


def run_batch(
    case: Case,
    steps: Sequence[Step],
    output: Path,
    *,
    opf: bool = False,
    workers: int = defaults.BATCH_WORKERS,
    scheduler: str | None = None,
    resume: bool = False,
    on_rows: Callable[[int], None] | None = None,
) -> BatchSummary:
    """Every scenario's row appended to ``output`` as its chunk finishes."""
    start = time.perf_counter()
    header = columns(case, opf)
    seen: set[str] = set()
    for step in steps:
        if step.label in seen:
            raise CaseError(
                f"scenario labels must be unique; {step.label!r} repeats", "scenarios", "scenarios", step.label
            )
        seen.add(step.label)
    refuse_special(output)
    if output.exists() and not resume:
        raise CaseError(f"{output} exists: pass --resume to finish it, or remove it", str(output))
    if opf:
        from mgflow.opf.model import build

        build(case)  # a case the EOPF cannot take fails here once, not in every row
    if scheduler is not None:
        check_scheduler_address(scheduler)
    check_writable(output.parent, "--out")
    with locked_csv(output) as handle:
        done = read_finished(handle, output, header, "scenario") if resume else {}
        todo = [s for s in steps if s.label not in done]
        if on_rows and done:
            on_rows(len(steps) - len(todo))
        failed: dict[str, int] = {}  # over the whole file, resumed rows included
        for status in (row.get("status") or "" for row in done.values()):
            if status not in ("converged", "optimal"):
                failed[status] = failed.get(status, 0) + 1
        unfinished = {s.label for s in todo}
        results = _execute(case, todo, opf, workers, scheduler)
        try:
            first = next(results, [])  # reach the executor (a scheduler may be down) before writing
            writer = csv.DictWriter(handle, fieldnames=header, extrasaction="ignore")
            if not done and handle.tell() == 0:
                with row_writes(output):
                    writer.writeheader()
            for rows in itertools.chain([first], results):
                with row_writes(output):
                    for row in rows:
                        writer.writerow(row)
                    handle.flush()
                for row in rows:
                    unfinished.discard(row["scenario"])
                    if row["status"] not in ("converged", "optimal"):
                        failed[row["status"]] = failed.get(row["status"], 0) + 1
                if on_rows:
                    on_rows(len(rows))
        except BrokenProcessPool:
            raise EnvironmentFaultError(_worker_lost(steps, unfinished, output)) from None
    timings = {"total": time.perf_counter() - start}
    return BatchSummary(len(steps), len(steps) - len(todo), len(todo), failed, output, timings)


def _worker_lost(steps: Sequence[Step], unfinished: set[str], output: Path) -> str:
    """What a batch whose worker process died says: which scenarios are left, and how on."""
    left = [s.label for s in steps if s.label in unfinished]
    shown = ", ".join(left[:10]) + (f" and {len(left) - 10} more" if len(left) > 10 else "")
    return (
        f"a worker process ended without finishing its scenarios (killed, or out of memory): {len(left)} "
        f"scenarios unfinished ({shown}); the finished rows are in {output}: run again with --resume to finish them"
    )


def _execute(
    case: Case, steps: list[Step], opf: bool, workers: int, scheduler: str | None
) -> Iterator[list[dict[str, Any]]]:
    data = case.to_dict()
    if scheduler is not None:
        yield from _execute_dask(data, case.source, steps, opf, scheduler)
    elif workers <= 1:
        for chunk in _chunks(steps, CHUNK):
            yield [evaluate(case, step, opf) for step in chunk]
    else:
        chunks = list(_chunks(steps, CHUNK))
        processes = max(1, min(workers, len(chunks)))  # no idle process beyond one per chunk
        initargs = (data, case.source, os.getpid())
        with ProcessPoolExecutor(max_workers=processes, initializer=_init_worker, initargs=initargs) as pool:
            futures = [pool.submit(_run_chunk, chunk, opf) for chunk in chunks]
            for future in as_completed(futures):
                yield future.result()


def _execute_dask(
    data: dict[str, Any], source: str, steps: list[Step], opf: bool, scheduler: str
) -> Iterator[list[dict[str, Any]]]:
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed
    except ImportError:
        raise EnvironmentFaultError("--scheduler needs dask.distributed: pip install 'mgflow[dask]'") from None
    client = connect(Client, scheduler)
    try:
        shared = client.scatter(data, broadcast=True)
        futures = [
            client.submit(_run_chunk_with, shared, source, chunk, opf, pure=False) for chunk in _chunks(steps, CHUNK)
        ]
        for future in dask_completed(futures):
            yield future.result()
    finally:
        client.close()
