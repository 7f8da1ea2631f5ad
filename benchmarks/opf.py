"""EOPF benchmarks (issue: EOPF, section 6). Prints a table; asserts nothing.

    python benchmarks/opf.py [--quick]

Anchor in the same run: scipy SLSQP over the Newton power flow (mgflow.opf.reference),
the approach of the thesis (fmincon, 1.58 s per optimisation there). The rows measure the
optimisation as before the small-signal check of each optimum became the default; the
rows marked "with the stability check" measure what `mgflow opf` does by default.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mgflow
from mgflow.cases import synthetic
from mgflow.opf.model import build
from mgflow.opf.optimize import optimize
from mgflow.opf.reference import optimize_slsqp
from mgflow.opf.run import run_profile
from mgflow.studies.profile import read_profile

sys.path.insert(0, str(Path(__file__).parent))
from common import Table, median_time, seconds

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args()
    many, few = (20, 3) if args.quick else (200, 10)
    table = Table()

    case = mgflow.load_case(ROOT / "cases" / "lab_3dg.yaml")
    anchor_runs: list = []
    anchor = median_time(lambda: anchor_runs.append(optimize_slsqp(case)), max(1, few // 3))
    anchor_text = f"SLSQP over Newton {seconds(anchor)} ({anchor_runs[-1].evaluations} power flows)"
    cold = median_time(lambda: optimize(case, stability_check=False), few)
    table.add(
        "lab_3dg, one EOPF cold (NLP build + solve + Newton re-check)",
        cold,
        "<= 100 ms",
        anchor_text,
        f"{cold / anchor:.3f}",
    )
    checked = median_time(lambda: optimize(case), few)
    table.add("lab_3dg, one EOPF cold, with the stability check", checked, "-", anchor_text, f"{checked / anchor:.3f}")

    problem = build(case)
    first = optimize(case, problem=problem, stability_check=False)
    warm = median_time(
        lambda: optimize(case, problem=problem, warm=first.warm, check=False, stability_check=False), many
    )
    table.add("lab_3dg, warm re-solve, same point (no re-check)", warm, "<= 5 ms", anchor_text, f"{warm / anchor:.4f}")
    warm_checked = median_time(lambda: optimize(case, problem=problem, warm=first.warm, stability_check=False), many)
    table.add(
        "lab_3dg, warm re-solve with Newton re-check", warm_checked, "-", anchor_text, f"{warm_checked / anchor:.4f}"
    )

    steps = read_profile(ROOT / "cases" / "profiles" / "lab_day.csv", case)
    run = run_profile(case, steps, stability_check=False)
    per_step = sorted(r["solve_time_s"] for r in run.rows[1:])
    table.add(
        "lab_day, IPOPT time per warm-started profile step (median)",
        per_step[len(per_step) // 2],
        "-",
        f"iterations {sorted(r['iterations'] for r in run.rows[1:])[len(per_step) // 2]} median",
    )
    profile = median_time(lambda: run_profile(case, steps, stability_check=False), few)
    table.add(
        "lab_day 24 steps end to end, baseline included", profile, "<= 0.3 s", anchor_text, f"{profile / anchor:.3f}"
    )
    profile_checked = median_time(lambda: run_profile(case, steps), few)
    table.add(
        "lab_day 24 steps end to end, with the stability check",
        profile_checked,
        "-",
        anchor_text,
        f"{profile_checked / anchor:.3f}",
    )

    big = synthetic(1000, 100, seed=1)
    start = time.perf_counter()
    big_problem = build(big)
    built = time.perf_counter()
    result = optimize(big, problem=big_problem, stability_check=False)
    done = time.perf_counter()
    table.add(
        f"synthetic 1000 buses / 100 droop units, one EOPF ({result.status}, {result.solver['iterations']} it)",
        done - start,
        "<= 5 s",
        f"build {seconds(built - start)}, solve+check {seconds(done - built)}",
    )
    table.print()


if __name__ == "__main__":
    main()
