"""Periodic steady state benchmarks (issue: mgflow pss, section 5). Prints a table; asserts nothing.

    python benchmarks/pss.py

Anchors: the thesis's MATLAB figures (Table 4.3, 714 s from the power flow on its 9-unit
system) cannot be run here and are quoted; in the same run, one period of pss_3dg by scipy's
solve_ivp (LSODA) on the same ODE with the same switching pieces, against the compiled
period map.
"""

from __future__ import annotations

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
    record = prep.compiled["record"]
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


def main() -> None:
    table = Table()
    case = mgflow.load_case(ROOT / "cases" / "pss_3dg.yaml")
    start = time.perf_counter()
    prep = prepare(case)
    table.add("pss_3dg build + compile (first run on this machine may compile)", time.perf_counter() - start, "<= 20 s")
    table.add("pss_3dg compile of this process", prep.timings_s["compile"], "<= 20 s")

    def solve_from_pf():
        return pss(case, init="pf")

    solved = median_time(solve_from_pf, 3)
    result = solve_from_pf()
    table.add(
        "pss_3dg from pf to 1e-10, 10 Floquet multipliers (built)",
        solved,
        "<= 0.3 s",
        "thesis Table 4.3 DEE (9 units) 714 s",
        f"{714.0 / solved:.0f}",
    )
    table.add("  Newton solve", result.timings_s["solve"], "-")
    table.add("  Floquet", result.timings_s["floquet"], "-")
    table.add("  waveforms and harmonics", result.timings_s["waveforms"], "-")
    cycles = median_time(lambda: pss(case, init="cycles:3"), 1)
    table.add("pss_3dg from cycles:3", cycles, "<= 6 s (pss_9dg)", "thesis Table 4.2, 1160 s", f"{1160.0 / cycles:.0f}")
    one_period = median_time(lambda: prep.problem.period(result.x0), 5)
    start = time.perf_counter()
    reference = scipy_period(prep, result.x0)
    anchor = time.perf_counter() - start
    gap = float(np.max(np.abs(reference - prep.problem.period(result.x0))))
    table.add(
        f"one period of pss_3dg, compiled RK4 (vs LSODA: max difference {gap:.1e} p.u.)",
        one_period,
        "-",
        f"solve_ivp LSODA {seconds(anchor)}",
        f"{anchor / one_period:.0f}",
    )
    table.print()


if __name__ == "__main__":
    main()
