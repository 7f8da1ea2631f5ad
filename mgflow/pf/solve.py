"""The power-flow entry point: compile, iterate, and report or raise."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mgflow import defaults, kinds
from mgflow.case.model import Case, CaseLike, as_case
from mgflow.errors import ConvergenceError
from mgflow.kinds import impedance_load
from mgflow.network import branch_values, compile_network
from mgflow.pf.diagnose import implausible
from mgflow.pf.formulation import Formulation, State
from mgflow.pf.islands import merge, split_islands
from mgflow.pf.linear import DENSE_MAX_SIZE, DenseSolver, OrderedSparseSolver
from mgflow.pf.newton import newton
from mgflow.pf.result import PowerFlowResult, build_result
from mgflow.pf.start import start_state

DEFAULT_TOL_PU = defaults.PF_TOL_PU
DEFAULT_MAX_ITER = defaults.PF_MAX_ITER


def linear_solver(form: Formulation) -> DenseSolver | OrderedSparseSolver:
    if form.layout.size <= DENSE_MAX_SIZE:
        return DenseSolver(form.pattern)
    return OrderedSparseSolver(form.pattern, *form.elimination_order())


def rounding_floor_pu(form: Formulation) -> float:
    """The smallest mismatch that floating point can resolve on this network: branches of
    near-zero impedance (case16am's x = 1e-8 ohm) make Y V the difference of huge terms.
    Machine epsilon times the largest row sum of |Y| (bounded by its parts' sums)."""
    net = form.net
    br, il = net.branches, net.impedance_loads
    parts = branch_values(br, 1.0)
    n = net.n_node
    rows = np.abs(net.g_shunt_pu + 1j * net.b_shunt_pu)  # float even with no branch at all
    rows += np.bincount(br.f, np.abs(parts.yff) + np.abs(parts.yft), n)
    rows += np.bincount(br.t, np.abs(parts.ytf) + np.abs(parts.ytt), n)
    rows += np.bincount(il.node, np.hypot(*impedance_load.admittance(il.r_pu, il.x_pu, 1.0)), n)
    return float(np.finfo(float).eps * np.max(rows, initial=0.0))


def worst_equation(residual: np.ndarray) -> int:
    """The equation of the largest mismatch: the first non-finite one where the iterate left
    the numbers (a NaN is no small mismatch), so that the error's worst mismatch is the last
    mismatch of its history."""
    bad = np.flatnonzero(~np.isfinite(residual))
    return int(bad[0]) if bad.size else int(np.argmax(np.abs(residual)))


def check_settings(tol: float, max_iter: int) -> None:
    """The Newton settings an API caller passes, refused like the CLI refuses them."""
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not np.isfinite(tol) or tol <= 0:
        raise ValueError(f"tol must be a finite number > 0 (p.u.), got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"max_iter must be a whole number >= 1, got {max_iter!r}")


def solve(
    case: CaseLike,
    *,
    tol: float = DEFAULT_TOL_PU,
    max_iter: int = DEFAULT_MAX_ITER,
    initial: State | None = None,
    on_iteration: Callable[[int, float], None] | None = None,
    formulation: Formulation | None = None,
    init: str = defaults.PF_INIT,
) -> PowerFlowResult:
    """Newton-Raphson power flow of ``case``; raises ConvergenceError when it fails.

    ``init`` is where the iteration starts (``mgflow.pf.start``: the case's start values,
    flat, or DC angles); ``initial`` warm-starts from an earlier state of the same network
    instead (a sweep's previous point); ``formulation`` reuses an already compiled
    network; without it the case keeps the equations compiled at its first solve, so that
    solving it again only iterates. A case of several energised islands is solved island
    by island. ``case`` may be the path of a case file; ``tol`` (> 0) and ``max_iter``
    (>= 1) are checked (ValueError).
    """
    case = as_case(case)
    check_settings(tol, max_iter)
    if formulation is None and initial is None:
        parts = split_islands(case)
        if len(parts) > 1:
            results = [solve(part, tol=tol, max_iter=max_iter, on_iteration=on_iteration, init=init) for part in parts]
            return merge(case, parts, results)
    start = time.perf_counter()
    if formulation is not None:
        floor = rounding_floor_pu(formulation)
        return _solve_on(case, formulation, floor, tol, max_iter, initial, on_iteration, init, start)
    compiled = case.derived("power_flow", _compile)
    if not compiled.in_use.acquire(blocking=False):
        # Another thread solves this case now: Y(nu) is refilled in place, so this one
        # takes equations of its own.
        compiled = _compile(case)
        compiled.in_use.acquire()
    try:
        return _solve_on(case, compiled.form, compiled.floor_pu, tol, max_iter, initial, on_iteration, init, start)
    finally:
        compiled.in_use.release()


@dataclass(frozen=True)
class _Compiled:
    """A case's power-flow equations and its rounding floor: per-network constants (the
    network arrays, Y's and the Jacobian's sparsity patterns), compiled once per case and
    kept with it (``Case.derived``), so that solving it again only iterates. Solves never
    change them (load scaling is a sweep's, on its own Formulation); Y(nu) is refilled in
    place when the frequency changes, which ``in_use`` keeps to one solve at a time."""

    form: Formulation
    floor_pu: float
    in_use: threading.Lock


def _compile(case: Case) -> _Compiled:
    form = Formulation(compile_network(case))
    return _Compiled(form, rounding_floor_pu(form), threading.Lock())


def _solve_on(
    case: Case,
    form: Formulation,
    floor: float,
    tol: float,
    max_iter: int,
    initial: State | None,
    on_iteration: Callable[[int, float], None] | None,
    init: str,
    start: float,
) -> PowerFlowResult:
    """The Newton iteration on compiled equations, and its result or ConvergenceError."""
    built = time.perf_counter()
    guess = initial.copy() if initial is not None else start_state(form, init)

    last: list[tuple[np.ndarray, State]] = []

    def state_at(x: np.ndarray) -> State:
        # Newton asks for the Jacobian at the point whose residual it just took.
        if not last or last[0][0] is not x:
            last[:] = [(x, form.unpack(x, guess))]
        return last[0][1]

    def residual(x: np.ndarray) -> np.ndarray:
        return form.residual(state_at(x))

    def jacobian(x: np.ndarray) -> np.ndarray:
        return form.jacobian_values(state_at(x))

    # A diverging iterate may overflow or leave the domain of V^alpha; the Newton loop
    # sees the non-finite mismatch and reports it, so the warnings say nothing more.
    with np.errstate(all="ignore"):
        solver = linear_solver(form)
        outcome = newton(residual, jacobian, form.pack(guess), solver.solve, tol, max_iter, on_iteration, floor)
    solved = time.perf_counter()
    if not outcome.converged:
        worst = worst_equation(outcome.residual)
        hints = implausible(form.net)
        raise ConvergenceError(
            f"the power flow of {case.name or case.source} did not converge: {outcome.reason}"
            + "".join(f"; implausible: {hint}" for hint in hints),
            iterations=outcome.iterations,
            mismatch_history=outcome.history,
            worst_equation=form.equation_label(worst),
            worst_mismatch=float(abs(outcome.residual[worst])),
        )
    state = state_at(outcome.x)  # the state of the last residual, with what it computed
    timings = {"build": built - start, "solve": solved - built}
    return build_result(form, state, outcome.history, tol, timings, floor)


def _hold_at_limit(src: dict[str, Any], q_kvar: float) -> str:
    """Turn the source row ``src`` into the kind its kind becomes held at a reactive limit
    (``SourceKind.held_at_q_limit``), injecting q_kvar; the keys the new kind does not read
    go. Says so, for the result's warnings."""
    old = kinds.SOURCE_KINDS[src["kind"]]
    new = kinds.SOURCE_KINDS[str(old.held_at_q_limit)]
    for key in set(old.keys) - set(new.keys):
        src.pop(key, None)
    src.update(kind=new.name, q_kvar=q_kvar)
    return f"source {src['id']}: held at its reactive limit {q_kvar:g} kvar ({old.name} -> {new.name})"


def solve_with_q_limits(case: CaseLike, **options: Any) -> PowerFlowResult:
    """The power flow with the reactive limits of pv sources enforced, as MATPOWER's
    ``enforce_q_lims``: every pv source whose Q leaves [q_min_kvar, q_max_kvar] becomes a
    pq source held at the violated limit, and the case is solved again, until none does.
    The result's warnings name every source so held."""
    case = as_case(case)
    current = case
    held: list[str] = []
    for _ in range(len(case.sources) + 1):
        result = solve(current, **options)
        limits = {
            src["id"]: (src.get("q_min_kvar"), src.get("q_max_kvar"))
            for src in current.sources
            if kinds.SOURCE_KINDS[src["kind"]].held_at_q_limit is not None
        }
        over: dict[str, float] = {}
        for src in result.sources:
            if src["id"] in limits:
                low, high = limits[src["id"]]
                if high is not None and src["q_kvar"] > high + 1e-9:
                    over[src["id"]] = high
                elif low is not None and src["q_kvar"] < low - 1e-9:
                    over[src["id"]] = low
        if not over:
            return replace(result, warnings=[*result.warnings, *held])
        data = current.to_dict()
        for src in data["sources"]:
            if src["id"] in over:
                held.append(_hold_at_limit(src, over[src["id"]]))
        current = case.edited(data)
    raise ConvergenceError(
        f"the reactive limits of {case.name or case.source} did not settle: every pv source was held at a limit "
        "and one is still violated"
    )
