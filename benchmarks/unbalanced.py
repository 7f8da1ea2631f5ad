"""Unbalanced power-flow benchmarks (issue 23, section 5). Prints a table; asserts nothing.

    python benchmarks/unbalanced.py            # needs dss-python (the test extra)
    python benchmarks/unbalanced.py --quick    # without the 8500-node feeder

Each row: mgflow from the read circuit to the result (the phase Newton with the regulators'
loop), its target, and OpenDSS's Solve after its compile in the same process (its Y build,
iterations and control loop) as the anchor, with the ratio mgflow / OpenDSS (goal <= 1).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from mgflow.dss import read_dss
from mgflow.unbalanced.from_dss import phase_circuit
from mgflow.unbalanced.regcontrol import solve_regulated

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # OpenDSS run as the tests run it
from common import Table, median_time, seconds
from dss_opendss import engine, run_until_solve, windows_copy

ROOT = Path(__file__).resolve().parents[1]

FEEDERS = (  # (name, entry script, target)
    ("IEEE 13", "13Bus/IEEE13Nodeckt.dss", "<= 5 ms"),
    ("IEEE 123", "123Bus/IEEE123Master.dss", "<= 20 ms"),
    ("European LV snapshot", "LVTestCase/Master.dss", "<= 30 ms"),
    ("IEEE 8500", "8500-Node/Master.dss", "<= 0.5 s"),
)
TABLE = Table()


def opendss_solve_time(script: Path, repeat: int) -> float:
    """OpenDSS's Solve of the compiled script, from its own start each time (a compile between)."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = windows_copy(script.parent, Path(tmp)) / script.name
        times = []
        for _ in range(repeat):
            dss = engine()
            run_until_solve(dss, copy)
            start = time.perf_counter()  # once: a second Solve starts from the first's solution
            dss.ActiveCircuit.Solution.Solve()
            times.append(time.perf_counter() - start)
        return sorted(times)[len(times) // 2]


def bench(name: str, script: Path, target: str, repeat: int) -> None:
    circuit = read_dss(script)
    measured = median_time(lambda: solve_regulated(phase_circuit(circuit)), repeat)
    anchor = opendss_solve_time(script, repeat)
    TABLE.add(f"{name}, read circuit -> result", measured, target, f"OpenDSS Solve {seconds(anchor)}",
              f"{measured / anchor:.1f}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, no 8500-node feeder")
    args = parser.parse_args()
    for name, entry, target in FEEDERS[:-1] if args.quick else FEEDERS:
        big = "8500" in entry
        bench(name, ROOT / "cases" / "opendss" / entry, target, 1 if big else (3 if args.quick else 9))
    TABLE.print()


if __name__ == "__main__":
    main()
