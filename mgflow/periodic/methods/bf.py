"""Brute force: the period map integrated cycle after cycle until the mismatch is below
the tolerance or ``max_cycles`` have run. Its mismatch contracts by max |mu| a cycle once
the slowest mode is left (the estimate RATE_WINDOW cycles give), which says how many more
cycles a capped run would need."""

from __future__ import annotations

import math
import time

import numpy as np

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Machinery
from mgflow.periodic.shooting import NewtonReport

RATE_WINDOW = 20  # the last cycles whose mismatches give the contraction a cycle
DIVERGED = 1e3  # a mismatch this many times the first: the orbit repels, brute force stops


def contraction(history: list[float]) -> float | None:
    """The mismatch's ratio a cycle, exp of the slope of log(mismatch) fitted over the last
    quarter of the cycles (at least RATE_WINDOW); None where that is not a steady geometric
    decrease (a fit explaining less than FIT of the variance): a run heading somewhere else
    than a periodic orbit, or still in its transient."""
    window = max(RATE_WINDOW, len(history) // 4)
    tail = np.asarray(history[-window:], dtype=float)
    if len(history) < RATE_WINDOW or not np.all(tail > 0.0):
        return None
    cycles = np.arange(len(tail), dtype=float)
    logs = np.log(tail)
    slope, intercept = np.polyfit(cycles, logs, 1)
    spread = float(np.sum((logs - logs.mean()) ** 2))
    explained = 1.0 - float(np.sum((logs - slope * cycles - intercept) ** 2)) / spread if spread > 0 else 0.0
    return float(np.exp(slope)) if explained >= FIT else None


FIT = 0.9


def cycles_to(tol: float, history: list[float]) -> float | None:
    """The cycles still needed to reach tol at the contraction seen, None if not contracting."""
    rate = contraction(history)
    if rate is None or not rate < 1.0:
        return None
    return max(0.0, math.log(tol / history[-1]) / math.log(rate))


def solve(m: Machinery, x0: FloatArray, tol: float, max_iter: int) -> NewtonReport:
    del max_iter  # brute force is capped in cycles, not iterations
    problem = m.problem
    start = time.perf_counter()
    x = x0.copy()
    history: list[float] = []
    times: list[float] = []
    r = np.zeros(0)
    for cycle in range(m.max_cycles + 1):
        image = problem.period(x)
        r = problem.residual(x, image)
        history.append(float(np.max(np.abs(r))))
        times.append(time.perf_counter() - start)
        diverged = not history[-1] <= DIVERGED * history[0]
        if m.on_cycle is not None:
            m.on_cycle(cycle + 1, m.max_cycles + 1)
        if history[-1] <= tol or diverged or cycle == m.max_cycles:
            break
        image[problem.angle_states] -= 2.0 * math.pi
        x = image
    converged = history[-1] <= tol
    full = np.zeros(len(x))
    full[problem.reduction.kept] = r
    note = "" if converged else _capped(tol, history, len(history) - 1)
    return NewtonReport(x, converged, history, [], 0, full, times_s=times, cycles=len(history), note=note)


def _capped(tol: float, history: list[float], cycles: int) -> str:
    rate = contraction(history)
    more = cycles_to(tol, history)
    if not math.isfinite(history[-1]):
        return f"brute force: the state overflowed after {cycles} cycles (the orbit repels: unstable)"
    if rate is None or more is None:
        return (
            f"brute force: no steady decrease of the mismatch in {cycles} cycles (from {history[0]:.3e} to "
            f"{history[-1]:.3e} p.u., up to {max(history):.3e}): the orbit repels (unstable), or the run is "
            "still far from it"
        )
    return (
        f"brute force stopped at {cycles} cycles (--max-cycles): the mismatch contracts by {rate:.6f} a cycle "
        f"(max |mu|), about {math.ceil(more)} more cycles to {tol:g}"
    )
