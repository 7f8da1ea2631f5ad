"""The power-flow entry point: compile, iterate, and report or raise."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from mgflow.case.model import Case
from mgflow.errors import ConvergenceError
from mgflow.network import compile_network
from mgflow.pf.formulation import Formulation, State
from mgflow.pf.linear import OrderedSolver
from mgflow.pf.newton import newton
from mgflow.pf.result import PowerFlowResult, build_result

DEFAULT_TOL_PU = 1e-8
DEFAULT_MAX_ITER = 30


def solve(
    case: Case,
    *,
    tol: float = DEFAULT_TOL_PU,
    max_iter: int = DEFAULT_MAX_ITER,
    initial: State | None = None,
    on_iteration: Callable[[int, float], None] | None = None,
    formulation: Formulation | None = None,
) -> PowerFlowResult:
    """Newton-Raphson power flow of ``case``; raises ConvergenceError when it fails.

    ``initial`` warm-starts from an earlier state of the same network (a sweep's previous
    point); ``formulation`` reuses an already compiled network.
    """
    start = time.perf_counter()
    form = formulation if formulation is not None else Formulation(compile_network(case))
    built = time.perf_counter()
    guess = initial.copy() if initial is not None else form.initial_state()

    def residual(x: np.ndarray) -> np.ndarray:
        return form.residual(form.unpack(x, guess))

    def jacobian(x: np.ndarray):  # type: ignore[no-untyped-def]
        return form.jacobian(form.unpack(x, guess))

    # A diverging iterate may overflow or leave the domain of V^alpha; the Newton loop
    # sees the non-finite mismatch and reports it, so the warnings say nothing more.
    with np.errstate(all="ignore"):
        solver = OrderedSolver(*form.elimination_order())
        outcome = newton(residual, jacobian, form.pack(guess), solver.solve, tol, max_iter, on_iteration)
    solved = time.perf_counter()
    if not outcome.converged:
        worst = int(np.nanargmax(np.abs(outcome.residual))) if np.isfinite(outcome.residual).any() else 0
        raise ConvergenceError(
            f"the power flow of {case.name or case.source} did not converge: {outcome.reason}",
            iterations=outcome.iterations,
            mismatch_history=outcome.history,
            worst_equation=form.equation_label(worst),
            worst_mismatch=float(abs(outcome.residual[worst])),
        )
    state = form.unpack(outcome.x, guess)
    timings = {"build": built - start, "solve": solved - built}
    result = build_result(form, state, outcome.history, tol, timings)
    timings["report"] = time.perf_counter() - solved
    return result
