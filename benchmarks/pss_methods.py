"""The transition-matrix methods of ``mgflow pss --method`` (issue: the thesis's methods,
section 5). Prints a table; asserts nothing.

    python benchmarks/pss_methods.py

Each method from the power flow to 1e-8 p.u. with all its Floquet multipliers (the solve
and multipliers; the build and compile, paid once a machine, apart), on pss_3dg and
pss_9dg. Anchors: the thesis's Table 4.3 (the same 9-unit system from its power flow, 10
kHz, MATLAB) is quoted, not run; in the same run, ND on one local worker against two, and
against a two-worker Dask LocalCluster on 127.0.0.1; brute force's cycles a second and its
projected time to 1e-8.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import mgflow
from mgflow.periodic.compare import compare_methods
from mgflow.periodic.run import prepare, pss

sys.path.insert(0, str(Path(__file__).parent))
from common import Table

ROOT = Path(__file__).resolve().parents[1]
TOL = 1e-8
TABLE_4_3_S = {"at": 1714.54, "ad": 1758.08, "nd": 5434.30, "dee": 714.31, "fd": 5348.51, "end": 2561.82}


def methods_rows(table: Table, name: str) -> None:
    case = mgflow.load_case(ROOT / "cases" / f"{name}.yaml")
    start = time.perf_counter()
    prepare(case)
    table.add(
        f"{name}: build + compile (the carrier functions of at, dee and fd compile on first use)",
        time.perf_counter() - start,
        "-",
    )
    comparison = compare_methods(case, "pf", TOL, max_cycles=5000)
    for run in comparison.runs:
        if not run.converged:
            table.add(f"{name} {run.method}: {run.message[:90]}", "-", "-")
            continue
        anchor = TABLE_4_3_S.get(run.method)
        target = "<= 30 s" if name == "pss_9dg" and run.method in ("at", "dee") else "-"
        mu = "-" if run.max_abs_multiplier is None else f"{run.max_abs_multiplier:.6f}"
        gap = comparison.gap_to_newton_krylov(run)
        table.add(
            f"{name} {run.method} ({len(run.mismatch_history) - 1} it, {run.cycles:g} cycles, max |mu| {mu}, "
            f"orbit {gap:.0e} from nk)",
            run.time_s,
            target,
            f"Table 4.3 {anchor} s" if anchor and name == "pss_9dg" else "-",
            f"{anchor / run.time_s:.0f}" if anchor and name == "pss_9dg" else "-",
        )
    table.add(f"{name}: fastest to {TOL:g} with the leading multipliers", comparison.fastest() or "none", "-")
    table.add(
        f"{name}: fastest to {TOL:g} with every multiplier", comparison.fastest(every_multiplier=True) or "none", "-"
    )


def parallel_rows(table: Table) -> None:
    case = mgflow.load_case(ROOT / "cases" / "pss_9dg.yaml")

    def nd_time(**where) -> float:
        result = pss(case, method="nd", tol=TOL, **where)
        return result.timings_s["solve"] + result.timings_s["floquet"]

    one = nd_time(workers=1)
    two = nd_time(workers=2)
    here = nd_time()
    table.add("pss_9dg nd on 1 local worker", one, "-")
    table.add("pss_9dg nd on 2 local workers", two, "<= 30 s", "1 worker", f"{one / two:.2f} (>= 1.7)")
    table.add("pss_9dg nd in this process (2 threads)", here, "-", "1 worker", f"{one / here:.2f}")
    try:
        from dask.distributed import LocalCluster
    except ImportError:
        table.add("pss_9dg nd on a Dask LocalCluster", "dask not installed", "-")
        return
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster:
        nd_time(scheduler=cluster.scheduler_address)  # the library shipped once
        dask = nd_time(scheduler=cluster.scheduler_address)
    table.add("pss_9dg nd on a 2-worker Dask LocalCluster", dask, "-", "1 worker", f"{one / dask:.2f} (>= 1.5)")


def brute_force_rows(table: Table) -> None:
    case = mgflow.load_case(ROOT / "cases" / "pss_9dg.yaml")
    reference = pss(case, floquet_count=1)
    result = pss(case, method="bf", tol=TOL, max_cycles=5000)
    per_s = len(result.mismatch_history) / result.timings_s["solve"]
    mu = reference.max_abs_multiplier
    projected = math.log(TOL / result.mismatch_history[0]) / math.log(mu)
    table.add(
        f"pss_9dg bf: {len(result.mismatch_history) - 1} cycles to {TOL:g} "
        f"(max |mu| {mu:.6f} projects {projected:.0f} from the start)",
        result.timings_s["solve"],
        "-",
        f"{per_s:.1f} cycles/s",
        f"projected {projected / per_s:.1f} s",
    )


def main() -> None:
    table = Table()
    methods_rows(table, "pss_3dg")
    methods_rows(table, "pss_9dg")
    parallel_rows(table)
    brute_force_rows(table)
    table.print()


if __name__ == "__main__":
    main()
