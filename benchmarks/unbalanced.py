"""Unbalanced power-flow benchmarks (issue 23, section 5). Prints a table; asserts nothing.

    python benchmarks/unbalanced.py            # needs dss-python (the test extra)
    python benchmarks/unbalanced.py --quick    # without the 8500-node feeder

Each row: mgflow from the read circuit to the result (the phase Newton with the regulators'
loop; for the shipped LV island, issue 24, its island Newton with the frequency an unknown), its
target, and OpenDSS's Solve after its compile in the same process (its Y build,
iterations and control loop) as the anchor, with the ratio mgflow / OpenDSS (goal <= 1). Each
time is the median of the repetitions, wall clock and (in brackets) the process's CPU time: on a
shared machine the CPU time is the steadier figure, and the ratio is taken on it.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from mgflow.dss import read_dss
from mgflow.unbalanced.feeder import read_circuit
from mgflow.unbalanced.from_dss import phase_circuit
from mgflow.unbalanced.island import solve_circuit_island
from mgflow.unbalanced.regcontrol import solve_regulated

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # OpenDSS run as the tests run it
from common import Table, seconds
from dss_opendss import engine, run_until_solve, windows_copy

ROOT = Path(__file__).resolve().parents[1]

FEEDERS = (  # (name, entry script, target)
    ("IEEE 13", "13Bus/IEEE13Nodeckt.dss", "<= 5 ms"),
    ("IEEE 123", "123Bus/IEEE123Master.dss", "<= 20 ms"),
    ("European LV snapshot", "LVTestCase/Master.dss", "<= 30 ms"),
    ("IEEE 8500", "8500-Node/Master.dss", "<= 0.5 s"),
)
TABLE = Table()


def _median(times: list[tuple[float, float]]) -> tuple[float, float]:
    """The median (wall, CPU) of the repetitions, each taken by its own order."""
    walls, cpus = sorted(t[0] for t in times), sorted(t[1] for t in times)
    return walls[len(walls) // 2], cpus[len(cpus) // 2]


def _timed(fn: Callable[[], object]) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


def opendss_solve_time(script: Path, repeat: int) -> tuple[float, float]:
    """OpenDSS's Solve of the compiled script, from its own start each time (a compile between)."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = windows_copy(script.parent, Path(tmp)) / script.name
        times = []
        for _ in range(repeat):
            dss = engine()
            run_until_solve(dss, copy)
            # once: a second Solve starts from the first's solution
            times.append(_timed(dss.ActiveCircuit.Solution.Solve))
        return _median(times)


def _shown(wall_cpu: tuple[float, float]) -> str:
    return f"{seconds(wall_cpu[0])} ({seconds(wall_cpu[1])} CPU)"


def bench(name: str, script: Path, target: str, repeat: int) -> None:
    circuit = read_dss(script)
    solve_regulated(phase_circuit(circuit))  # warm caches and imports
    measured = _median([_timed(lambda: solve_regulated(phase_circuit(circuit))) for _ in range(repeat)])
    anchor = opendss_solve_time(script, repeat)
    TABLE.add(f"{name}, read circuit -> result", _shown(measured), target, f"OpenDSS Solve {_shown(anchor)}",
              f"{measured[1] / anchor[1]:.1f}")  # fmt: skip


ISLANDS = (  # (name, case, target, the grid-connected feeder whose OpenDSS Solve anchors it)
    ("European LV island (droop)", "lv_island.yaml", "<= 50 ms", "LVTestCase/Master.dss"),
    ("European LV island (hierarchical)", "lv_island_hierarchical.yaml", "<= 50 ms", "LVTestCase/Master.dss"),
)


def bench_island(name: str, case: Path, target: str, anchor_script: Path, repeat: int) -> None:
    circuit, _ = read_circuit(case)
    solve_circuit_island(circuit)  # warm caches and imports
    measured = _median([_timed(lambda: solve_circuit_island(circuit)) for _ in range(repeat)])
    anchor = opendss_solve_time(anchor_script, repeat)
    TABLE.add(f"{name}, read circuit -> solution", _shown(measured), target,
              f"OpenDSS Solve of the feeder {_shown(anchor)}", f"{measured[1] / anchor[1]:.1f}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, no 8500-node feeder")
    args = parser.parse_args()
    for name, entry, target in FEEDERS[:-1] if args.quick else FEEDERS:
        big = "8500" in entry
        bench(name, ROOT / "cases" / "opendss" / entry, target, 1 if big else (3 if args.quick else 9))
    for name, case, target, anchor in ISLANDS:
        bench_island(name, ROOT / "cases" / case, target, ROOT / "cases" / "opendss" / anchor, 3 if args.quick else 9)
    TABLE.print()


if __name__ == "__main__":
    main()
