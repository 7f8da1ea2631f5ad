"""Sweep and batch benchmarks (issue: sweeps and batches, section 5). Prints a table.

python benchmarks/studies.py [--quick]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import mgflow
from mgflow.studies.batch import run_batch
from mgflow.studies.profile import read_profile
from mgflow.studies.sweep import sweep

sys.path.insert(0, str(Path(__file__).parent))
from common import Table, median_time, seconds

ROOT = Path(__file__).resolve().parents[1]


def scenarios(path: Path, n: int) -> Path:
    rng = np.random.default_rng(0)
    rows = ["scenario,L4.p_kw,L12.p_kw,AC10.p_kw"]
    rows += [f"{k},{rng.uniform(5, 25):.4f},{rng.uniform(2, 8):.4f},{rng.uniform(0, 10):.4f}" for k in range(n)]
    path.write_text("\n".join(rows) + "\n")
    return path


def timed(fn: Callable[[], object]) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="1,000 scenarios instead of 10,000")
    args = parser.parse_args()
    table = Table()
    case = mgflow.load_case(ROOT / "cases" / "hierarchical_12bus.yaml")

    lambdas = np.linspace(0.0, 1.0, 1000)
    measured = median_time(lambda: sweep(case, lambdas, ["L4"]), 3 if args.quick else 7)
    table.add("hierarchical_12bus, 1,000-point lambda sweep of L4, one process", measured, "<= 1 s")

    n = 1000 if args.quick else 10000
    with tempfile.TemporaryDirectory() as tmp:
        steps = read_profile(scenarios(Path(tmp) / "s.csv", n), case, check_steps=False)
        # One worker is the in-process executor: the speed-up includes the pool's own costs.
        serial = timed(lambda: run_batch(case, steps, Path(tmp) / "serial.csv"))
        pool = timed(lambda: run_batch(case, steps, Path(tmp) / "pool.csv", workers=2))
        table.add(
            f"{n:,}-scenario batch, 12-bus, 1 worker (in-process)", serial, "-", f"{serial / n * 1e3:.2f} ms/scenario"
        )
        table.add(
            f"{n:,}-scenario batch, 12-bus, 2 local worker processes",
            pool,
            "speed-up >= 1.7",
            f"1 worker {seconds(serial)}",
            f"speed-up {serial / pool:.2f}",
        )
    table.print()


if __name__ == "__main__":
    main()
