"""A generic Newton-Raphson iteration on a sparse system, with its convergence history."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from mgflow.errors import SingularMatrixError
from mgflow.network import FloatArray

J = TypeVar("J")  # the Jacobian in whatever form linear_solve takes

# Past this mismatch (p.u.) the iteration is diverging; going on only wastes time.
DIVERGED_PU = 1e8


@dataclass
class NewtonOutcome:
    x: FloatArray
    residual: FloatArray
    converged: bool
    iterations: int
    history: list[float] = field(default_factory=list)
    reason: str = ""


def newton(
    residual: Callable[[FloatArray], FloatArray],
    jacobian: Callable[[FloatArray], J],
    x0: FloatArray,
    linear_solve: Callable[[J, FloatArray], FloatArray],
    tol: float,
    max_iter: int,
    on_iteration: Callable[[int, float], None] | None = None,
    floor: float = 0.0,
) -> NewtonOutcome:
    """Iterate x <- x - J(x)^-1 F(x) until max|F| <= tol; never raises on failure.

    Below ``floor`` (the mismatch that rounding alone can leave) an iteration that no
    longer halves the mismatch has converged as far as floating point allows: it stops
    there, converged, rather than spin to max_iter."""
    x = x0.copy()
    f = residual(x)
    history = [float(np.max(np.abs(f), initial=0.0))]
    if on_iteration:
        on_iteration(0, history[-1])
    for iteration in range(1, max_iter + 1):
        if history[-1] <= tol:
            return NewtonOutcome(x, f, True, iteration - 1, history)
        try:
            step = linear_solve(jacobian(x), -f)
        except SingularMatrixError as exc:
            return NewtonOutcome(x, f, False, iteration - 1, history, f"singular Jacobian ({exc})")
        x = x + step
        f = residual(x)
        norm = float(np.max(np.abs(f), initial=0.0))
        history.append(norm)
        if on_iteration:
            on_iteration(iteration, norm)
        if not np.isfinite(norm) or norm > DIVERGED_PU:
            return NewtonOutcome(x, f, False, iteration, history, "the iteration diverged")
        if tol < norm <= floor and norm > 0.5 * history[-2]:
            return NewtonOutcome(x, f, True, iteration, history, "stalled at the rounding floor")
    converged = history[-1] <= tol
    reason = "" if converged else f"no convergence in {max_iter} iterations"
    return NewtonOutcome(x, f, converged, max_iter, history, reason)
