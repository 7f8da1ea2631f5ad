"""Impedance scan benchmarks (issue: mgflow scan, section 5). Prints a table; asserts nothing.

    python benchmarks/scan.py

The figure is the 2000-point grid (every frequency's Z_kk at the chosen buses) with the
network built; the refinement of the resonances and the power flow for the loads are
reported apart. Anchor, in the same run: a dense numpy inverse of the same admittance
matrix per frequency. The whole scan's row (target 3x its grid) gives its ratio to the
grid alone run just before it (the same kind of work: one sparse factorization a
frequency, single-threaded), RUNS times interleaved: the best of each in wall and in CPU
time (the least disturbed by the machine's other work), each run's CPU ratio, the
refinement's points a resonance counted, and its own timings (network and power flow,
grid, resonances).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

import mgflow
import mgflow.scan.run as run_module
from mgflow.network import compile_network
from mgflow.scan.network import DENSE_MAX, ScanNetwork, admittance_at, admittance_stack, driving_points, scan_network
from mgflow.scan.run import impedances, scan

sys.path.insert(0, str(Path(__file__).parent))
from common import Table, median_time

ROOT = Path(__file__).resolve().parents[1]
POINTS = 2000


def synthetic(n_bus: int) -> mgflow.Case:
    """A meshed 1000-bus feeder: a ring of rings, RL lines, a load at every bus, one slack."""
    rng = np.random.default_rng(7)
    buses = [{"id": f"B{k}"} for k in range(n_bus)]
    lines = [
        {"id": f"L{k}", "from": f"B{k}", "to": f"B{k + 1}", "r_ohm": 0.01, "l_mh": 0.03, "c_uf": 0.5}
        for k in range(n_bus - 1)
    ]
    lines += [
        {"id": f"T{k}", "from": f"B{k}", "to": f"B{k + 37}", "r_ohm": 0.03, "l_mh": 0.09}
        for k in range(0, n_bus - 37, 50)
    ]
    loads = [
        {"id": f"D{k}", "bus": f"B{k}", "p_kw": float(rng.uniform(0.5, 2.0)), "q_kvar": 0.3} for k in range(1, n_bus)
    ]
    return mgflow.Case.from_dict(
        {
            "mgflow": 1,
            "name": f"synthetic-{n_bus}",
            "base": {"s_kva": 1000, "v_kv": 11.0, "f_hz": 50},
            "buses": buses,
            "lines": lines,
            "loads": loads,
            "sources": [{"id": "G", "bus": "B0", "kind": "slack", "v_pu": 1.0}],
        }
    )


def row(table: Table, label: str, case: mgflow.Case, buses: tuple[str, ...] | None, target: str) -> None:
    sn = scan_network(case)
    nodes = np.arange(sn.net.n_node) if buses is None else np.array([sn.net.node_ids.index(b) for b in buses])
    f_nom = sn.net.omega_nom_rad_s / (2 * np.pi)
    nu = np.geomspace(10.0, 10_000.0, POINTS) / f_nom
    figure = median_time(lambda: impedances(sn, nu, nodes), 3)
    start = time.perf_counter()
    z = impedances(sn, nu[:50], nodes)
    if len(sn.open_nodes) <= DENSE_MAX:
        stack = admittance_stack(sn, nu[:50])
        dense = np.array([np.linalg.inv(y) for y in stack])
    else:
        dense = np.array([np.linalg.inv(admittance_at(sn, float(w)).toarray()) for w in nu[:50]])
    anchor = (time.perf_counter() - start) * POINTS / 50
    open_index = {int(n): k for k, n in enumerate(sn.open_nodes)}
    k = open_index[int(nodes[-1])]
    gap = float(np.max(np.abs(z[:, -1] / sn.z_base_ohm[nodes[-1]] - dense[:, k, k])))
    table.add(
        f"{label}: {POINTS}-point grid at {len(nodes)} nodes (dense-inverse gap {gap:.0e} p.u.)",
        figure,
        target,
        f"numpy inverse a frequency {anchor:.3f} s (from 50)",
        f"{anchor / figure:.1f}",
    )
    whole_row(table, label, case, buses, sn, nu, nodes)


RUNS = 5  # the whole scan and its grid, interleaved: a load that comes and goes meets both


def whole_row(
    table: Table,
    label: str,
    case: mgflow.Case,
    buses: tuple[str, ...] | None,
    sn: ScanNetwork,
    nu: np.ndarray,
    nodes: np.ndarray,
) -> None:
    """The whole scan against its anchor, the grid alone (the same sparse factorizations,
    one a frequency) run just before each of RUNS scans: the best of each, in wall time
    and in CPU time (which the other processes on the machine inflate less), and the work
    counted (the refinement's points: one factorization each)."""
    points = [0]

    def counted(sn: ScanNetwork, nu: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        points[0] += len(nu)
        return driving_points(sn, nu, at)

    grid_wall, grid_cpu, whole_wall, whole_cpu, own = [], [], [], [], []
    run_module.driving_points = counted
    try:
        for _ in range(RUNS):
            wall, cpu = time.perf_counter(), time.process_time()
            impedances(sn, nu, nodes)
            grid_wall.append(time.perf_counter() - wall)
            grid_cpu.append(time.process_time() - cpu)
            points[0] = 0
            wall, cpu = time.perf_counter(), time.process_time()
            result = scan(case, buses, points=POINTS, max_entries=2**62)  # the dense check's cap: not this path's
            whole_wall.append(time.perf_counter() - wall)
            whole_cpu.append(time.process_time() - cpu)
            own.append(whole_wall[-1] / result.timings_s["grid"])
    finally:
        run_module.driving_points = driving_points
    parts = ", ".join(f"{name} {t:.3f} s" for name, t in result.timings_s.items())
    found = len(result.resonances)
    each = ", ".join(f"{w / g:.2f}" for w, g in zip(whole_cpu, grid_cpu, strict=True))
    table.add(
        f"{label}: whole scan (power flow, grid, {found} resonances refined at {points[0] / max(found, 1):.1f} "
        f"points each: {parts})",
        f"{min(whole_wall) / min(grid_wall):.2f}x",
        "<= 3x the grid",
        f"the grid alone before each of {RUNS} runs, best of each: wall {min(whole_wall):.2f} / {min(grid_wall):.2f} s",
        f"CPU best {min(whole_cpu) / min(grid_cpu):.2f}x (each run {each}); "
        f"wall over its own grid stage, median {statistics.median(own):.2f}x",
    )


def closed_loop_row(table: Table, case: mgflow.Case, target: str) -> None:
    """The linearised model built (model, power flow, Jacobians, eigendecomposition) and
    evaluated at every node on the grid; anchor: a dense solve of (s I - A) a frequency."""
    import dataclasses

    from mgflow.scan.closed_loop import closed_loop

    nodes = compile_network(case).node_ids
    every = np.arange(len(nodes))
    f = np.geomspace(10.0, 10_000.0, POINTS)
    figure = median_time(lambda: closed_loop(case, nodes).impedances_pu(f, every, every), 3)
    loop = closed_loop(case, nodes)
    start = time.perf_counter()
    dataclasses.replace(loop, modal=False).impedances_pu(f[:50], every, every)
    anchor = (time.perf_counter() - start) * POINTS / 50
    table.add(
        f"hierarchical_12bus, closed-loop: build + {POINTS}-point grid at {len(nodes)} nodes "
        f"({len(loop.eigenvalues)} states, modal {loop.modal})",
        figure,
        target,
        f"dense solve a frequency {anchor:.3f} s (from 50)",
        f"{anchor / figure:.1f}",
    )


def main() -> None:
    table = Table()
    row(
        table,
        "hierarchical_12bus, passive",
        mgflow.load_case(ROOT / "cases" / "hierarchical_12bus.yaml"),
        None,
        "<= 50 ms",
    )
    closed_loop_row(table, mgflow.load_case(ROOT / "cases" / "hierarchical_12bus.yaml"), "<= 0.3 s")
    big = synthetic(1000)
    row(table, "synthetic 1000-bus", big, tuple(f"B{k}" for k in range(5, 1000, 100)), "<= 2 s")
    table.print()


if __name__ == "__main__":
    main()
