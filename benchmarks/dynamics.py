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
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import mgflow
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.events import Event, apply_event
from mgflow.dynamics.modes import operating_point_modes, state_matrix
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args()
    few = 3 if args.quick else 7
    table = Table()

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
    table.print()


if __name__ == "__main__":
    main()
