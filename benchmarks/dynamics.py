"""Time-domain benchmarks (issue: averaged model, section 5). Prints a table; asserts nothing.

    python benchmarks/dynamics.py [--quick]

Anchors in the same run: for the simulation, scipy's BDF (solve_ivp) on the same model with
the network voltages eliminated by Newton at every evaluation and the exact Jacobian of the
reduced ODE, the usual way to integrate such a model in Python; for the command-line run of
``mgflow modes``, the start of a bare ``python -c pass``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

import mgflow
from mgflow.cases import synthetic
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.events import Event, apply_event
from mgflow.dynamics.modes import operating_point_modes, reduced_state_matrix, reduction, state_matrix
from mgflow.dynamics.operating_point import accurate_power_flow, power_flow_point
from mgflow.dynamics.simulate import initial_point, simulate
from mgflow.dynamics.validate import validate
from mgflow.opf.optimize import optimize

sys.path.insert(0, str(Path(__file__).parent))
from common import Table, median_time, seconds

ROOT = Path(__file__).resolve().parents[1]
STEP = Event(0.0, "load", "L4", {"p_kw": 20.0, "q_kvar": 10.245})


def scipy_bdf(model, x0, z0, p, t_end_s):
    """The anchor: solve_ivp BDF on x' = f(x, z(x)), same tolerances as mgflow simulate."""
    z_last = [z0]

    def reduced(x):
        z_last[0] = model.solve_algebraic(x, z_last[0], p)
        return z_last[0]

    def rhs(_t, x):
        return model.derivatives(x, reduced(x), p)[0]

    def jac(_t, x):
        return state_matrix(model, x, reduced(x), p)

    return solve_ivp(rhs, (0.0, t_end_s), x0, method="BDF", jac=jac, rtol=1e-8, atol=1e-10)


def large_modes(table: Table, sizes: tuple[int, ...], repeat: int) -> None:
    """``mgflow modes`` in process (power flow, linearisation, reduction, every eigenvalue,
    the ten listed modes' participation factors: what ``--json`` prints) on synthetic
    droop islands of n buses and n / 10 units, against its anchor in the same run: LAPACK's
    eigenvalues alone (scipy.linalg.eigvals, no vectors) of the very reduced dense A it
    works on. The two are timed in turn, so that a load on the machine hits both alike;
    the ratio of their CPU seconds (every thread's) is shown too, as a shared machine
    stretches wall times unevenly. On a machine shared with other work, run it with
    OPENBLAS_NUM_THREADS=1: OpenBLAS's threads spin waiting for a core and both figures
    then measure the contention (on 2 loaded cores, 300 buses took 58 s against 1.3 s)."""
    for n_bus in sizes:
        model = build_model(synthetic(n_bus, n_bus // 10, seed=1))
        x, z = power_flow_point(model, accurate_power_flow(model.net.case))
        a_r = reduced_state_matrix(state_matrix(model, x, z, model.p_nominal), reduction(model))
        runs: dict[str, Callable[[], object]] = {
            "modes": lambda model=model: operating_point_modes(model).to_dict(10),
            "lapack": lambda a_r=a_r: scipy.linalg.eigvals(a_r),
        }
        walls: dict[str, list[float]] = {name: [] for name in runs}
        cpus: dict[str, list[float]] = {name: [] for name in runs}
        for _ in range(repeat):
            for name, run in runs.items():
                wall, cpu = time.perf_counter(), time.process_time()
                run()
                walls[name].append(time.perf_counter() - wall)
                cpus[name].append(time.process_time() - cpu)
        modes_s, lapack_s = (float(np.median(walls[name])) for name in runs)
        modes_cpu, lapack_cpu = (float(np.median(cpus[name])) for name in runs)
        table.add(
            f"modes in process, synthetic {n_bus} buses / {n_bus // 10} units ({len(a_r)} reduced states; "
            f"CPU {modes_cpu:.2f} s)",
            modes_s,
            "<= 1.5 x anchor" if n_bus >= 1000 else "-",
            f"LAPACK eigvals of A_r {seconds(lapack_s)} (CPU {lapack_cpu:.2f} s, ratio {modes_cpu / lapack_cpu:.2f})",
            f"{modes_s / lapack_s:.2f}",
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--only-modes", action="store_true", help="the synthetic modes rows alone")
    args = parser.parse_args()
    few = 3 if args.quick else 7
    table = Table()
    sizes = (100, 300, 1000)
    if args.only_modes:
        large_modes(table, sizes, 1 if args.quick else 3)
        table.print()
        return

    case_path = ROOT / "cases" / "hierarchical_12bus.yaml"
    case = mgflow.load_case(case_path)
    model = build_model(case)
    build_s = median_time(lambda: build_model(case), few)
    runs: list = []
    sim_s = median_time(lambda: runs.append(simulate(model, 2.0, events=[STEP])), few)
    run = runs[-1]
    x0, z0 = initial_point(model, "pf")
    x1, p1 = apply_event(model, STEP, x0, model.p_nominal)
    z1 = model.solve_algebraic(x1, z0, p1)
    start = time.perf_counter()
    anchor = scipy_bdf(model, x1, z1, p1, 2.0)
    anchor_s = time.perf_counter() - start
    agreement = float(np.max(np.abs(anchor.y[:, -1] - run.x)))
    anchor_text = f"scipy BDF {seconds(anchor_s)}, {anchor.t.size - 1} steps"
    table.add(
        f"hierarchical_12bus, 2 s after a load step (IDAS, {run.steps} steps, {model.n_x} states + "
        f"{model.n_z} algebraic; final states agree with the anchor to {agreement:.1e})",
        sim_s,
        "<= 10 s",
        anchor_text,
        f"{sim_s / anchor_s:.3f}",
    )
    table.add("hierarchical_12bus, model build (CasADi SX)", build_s, "-")

    modes_in_process = median_time(lambda: operating_point_modes(build_model(case)), few)
    table.add("hierarchical_12bus modes in process (build + power flow + eigenvalues)", modes_in_process, "-")
    command = [sys.executable, "-m", "mgflow", "modes", str(case_path)]
    bare = median_time(lambda: subprocess.run([sys.executable, "-c", "pass"], check=True), few)
    cli = median_time(lambda: subprocess.run(command, check=True, capture_output=True), few)
    table.add(
        "`mgflow modes hierarchical_12bus.yaml`, whole process",
        cli,
        "<= 0.5 s",
        f"python -c pass {seconds(bare)}",
        f"{cli / bare:.1f}",
    )

    for name in ("hierarchical_12bus", "droop_12bus", "lab_3dg"):
        result = validate(mgflow.load_case(ROOT / "cases" / f"{name}.yaml"))
        worst = ", ".join(f"{k} {v:.1e}" for k, v in result.max_error.items())
        table.add(
            f"validate {name}: flat start to steady state ({result.simulated_s:g} s simulated, "
            f"{result.steps} steps; {worst})",
            result.wall_s,
            "-",
        )

    lab = mgflow.load_case(ROOT / "cases" / "lab_3dg.yaml")
    data = lab.to_dict()
    data["opf"]["min_damping_per_s"] = 1.0
    margin_case = mgflow.Case.from_dict(data, lab.source)
    plain = median_time(lambda: optimize(lab, stability_check=False), few)
    with_margin = median_time(lambda: optimize(margin_case), few)
    table.add(
        "lab_3dg EOPF with opf.min_damping_per_s 1.0 (cold, cutting planes)",
        with_margin,
        "-",
        f"plain EOPF {seconds(plain)}",
        f"{with_margin / plain:.1f}",
    )
    large_modes(table, sizes, 1 if args.quick else 3)
    table.print()


if __name__ == "__main__":
    main()
