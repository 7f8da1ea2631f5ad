"""Periodic steady state benchmarks (issue: mgflow pss, section 5). Prints a table; asserts nothing.

    python benchmarks/pss.py

Anchors: the thesis's MATLAB figures (Tables 4.2 and 4.3, 1160 s and 714 s by its fastest
method on its 9-unit system) cannot be run here and are quoted; in the same run, one period
of each case by scipy's solve_ivp (LSODA) on the same ODE with the same switching pieces
(pss_9dg's 16 800 take about 30 s), against the compiled period map. The figure is the
solve and Floquet phases with the model built and compiled (the median of three runs); the
build and compile are reported apart. On a machine shared with other work, run it with
OPENBLAS_NUM_THREADS=1: OpenBLAS's threads spin waiting for a busy core in Floquet's small
dense solves (pss_9dg's Floquet took 23-31 s so on a loaded 2-core machine, 2.5 s with
one BLAS thread; the blocks of Phi V run on CasADi's threads either way).
"""

from __future__ import annotations

import resource
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import mgflow
from mgflow.periodic.run import prepare, pss

sys.path.insert(0, str(Path(__file__).parent))
from common import Table, median_time, seconds

ROOT = Path(__file__).resolve().parents[1]


def scipy_period(prep, x0):
    """One period with solve_ivp (LSODA, rtol 1e-9), piece by piece between the same
    switching instants the compiled map uses (read from its record)."""
    record = prep.functions.record
    p = prep.model.p_nominal
    t_ends, levels, _ = (np.asarray(out, dtype=float) for out in record(x0, p))
    t_ends = t_ends.ravel()
    f = prep.ode.f
    x = x0.copy()
    start = 0.0
    for k, end in enumerate(t_ends):
        if end - start <= 0.0:
            continue
        u = levels[:, k]
        sol = solve_ivp(
            lambda t, y, u=u: np.asarray(f(t, y, p, u), dtype=float).ravel(),
            (start, end),
            x,
            method="LSODA",
            rtol=1e-9,
            atol=1e-12,
        )
        x, start = sol.y[:, -1], end
    return x


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def solve_and_floquet(result) -> float:
    return result.timings_s["solve"] + result.timings_s["floquet"]


def thesis_rows(table: Table, name: str, target_pf: str, target_cycles: str) -> None:
    """From the power flow and from three cycles, to 1e-10 with 10 multipliers (the solve and
    Floquet phases, built), against the thesis's fastest method on its 9-unit system."""
    case = mgflow.load_case(ROOT / "cases" / f"{name}.yaml")
    start, compiler_s = time.perf_counter(), _children_cpu_s()
    prep = prepare(case)
    table.add(f"{name} build + compile (compiles once a machine)", time.perf_counter() - start, "compile <= 20 s")
    table.add("  of which compile in this process", prep.timings_s["compile"], "-")
    # the compiler's CPU time, the work of the compile: a shared machine's load inflates it far less than the wall time
    compiler = _children_cpu_s() - compiler_s
    table.add("  compiler CPU-seconds, all libraries (the compile: at least this over the cores)", compiler, "-")
    runs = [pss(case, init="pf") for _ in range(3)]
    result = sorted(runs, key=solve_and_floquet)[1]
    figure = solve_and_floquet(result)
    table.add(
        f"{name} from pf, solve + Floquet ({result.iterations} iterations, {result.products} products)",
        figure,
        target_pf,
        "thesis Table 4.3 DEE 714 s",
        f"{714.0 / figure:.0f}",
    )
    newton_products = sum(result.krylov_iterations)
    table.add(f"  Newton solve ({newton_products} products in GMRES)", result.timings_s["solve"], "-")
    table.add(f"  Floquet ({result.products - newton_products} products)", result.timings_s["floquet"], "-")
    table.add("  waveforms and harmonics", result.timings_s["waveforms"], "-")
    # the work, which a shared machine's load inflates far less than the wall time (the
    # blocks of Phi V run on threads: their CPU-seconds are those of every core)
    cpu_s = time.process_time()
    pss(prep, init="pf")
    cpu_s = time.process_time() - cpu_s
    table.add("  process CPU-seconds of pss on the prepared map (solve, Floquet, waveforms)", cpu_s, "-")
    cycles = pss(case, init="cycles:3")
    figure = solve_and_floquet(cycles) + cycles.timings_s["init"]
    table.add(
        f"{name} from cycles:3 ({cycles.iterations} iterations)",
        figure,
        target_cycles,
        "thesis Table 4.2 DEE 1160 s",
        f"{1160.0 / figure:.0f}",
    )
    one_period = median_time(lambda: prep.problem.period(result.x0), 5)
    start = time.perf_counter()
    reference = scipy_period(prep, result.x0)
    anchor = time.perf_counter() - start
    gap = float(np.max(np.abs(reference - prep.problem.period(result.x0))))
    table.add(
        f"one period of {name}, compiled RK4 (vs LSODA: max difference {gap:.1e} p.u.)",
        one_period,
        "-",
        f"solve_ivp LSODA {seconds(anchor)}",
        f"{anchor / one_period:.0f}",
    )


def main() -> None:
    table = Table()
    thesis_rows(table, "pss_3dg", "<= 0.3 s", "-")
    thesis_rows(table, "pss_9dg", "<= 3 s", "<= 6 s")
    table.print()


if __name__ == "__main__":
    main()
