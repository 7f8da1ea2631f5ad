"""A small-signal stability margin for the EOPF: every mode of the averaged model at the
optimum has a real part of at most -opf.min_damping_per_s.

The spectral abscissa sigma(d) (the largest real part, d the scaled decisions kp, kq, v_set)
is not a smooth function IPOPT could take as a constraint. It is enforced by cutting planes,
as in eigenvalue-sensitivity stability-constrained OPF: at an optimum that violates the
margin, sigma and its gradient (central differences, each point a Newton power flow and an
eigenvalue decomposition of the model) give the linear constraint
    sigma(d*) + grad sigma . (d - d*) <= -margin,
which is added to the NLP (it has slots for them) and the NLP is solved again from the last
optimum, until the margin holds or the slots run out.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from mgflow.case.model import Case
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.model import Model
from mgflow.dynamics.modes import rightmost_real_part
from mgflow.dynamics.operating_point import accurate_power_flow, power_flow_point
from mgflow.dynamics.simulate import MODES_CHECK_MAX_STATES
from mgflow.dynamics.stability import verdict
from mgflow.errors import CaseError, ConvergenceError
from mgflow.network import FloatArray
from mgflow.opf.model import OpfProblem
from mgflow.opf.optimize import OpfResult

GRADIENT_STEP = 1e-5  # in the scaled decisions (kp / kp_ref, kq / kq_ref, v_set)
OVERSHOOT = 1.02  # each cut asks for 2 % more margin than required, so the iteration ends


def _decisions(problem: OpfProblem, d: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(kp, kq, v_set) of every unit from the scaled decision vector."""
    n = len(problem.net.units.ids)
    return d[:n] * problem.kp_ref, d[n : 2 * n] * problem.kq_ref, d[2 * n :]


def spectral_abscissa(case: Case, model: Model, problem: OpfProblem, d: FloatArray) -> float:
    """The largest real part of the modes of ``case`` run with the decisions d; ``model`` is
    the averaged model of ``case`` (its droop settings are parameters)."""
    kp, kq, v_set = _decisions(problem, d)
    ids = problem.net.units.ids
    settings = [
        (i, key, float(v))
        for key, values in (("kp", kp), ("kq", kq), ("v_set_pu", v_set))
        for i, v in zip(ids, values, strict=True)
    ]
    x, z = power_flow_point(model, accurate_power_flow(case.with_values(settings)))
    return rightmost_real_part(model, x, z, model.with_droop(model.p_nominal, kp, kq, v_set))


BISECTIONS = 8  # steps of the fallback search between a stable point and the optimum


class StabilityCheck:
    """The rightmost mode at optima of one case as its loads and droop settings change
    (a profile's or a batch's steps), on one averaged model built once: the loads and the
    droop settings are parameters of the model. None where the units have no filters."""

    def __init__(self, case: Case) -> None:
        self.refused: str | None = None  # why the model cannot be built, where the line table says so
        try:
            self.model: Model | None = build_model(case)
        except CaseError as error:
            self.model = None
            if (error.table, error.key) == ("lines", "model"):
                self.refused = error.message

    def at(self, case: Case, settings: list[tuple[str, str, float]]) -> dict[str, Any] | None:
        model = self.model
        if model is None:
            # The EOPF takes line models the time-domain model does not: say so, not silence.
            return None if self.refused is None else {"checked": False, "message": f"not checked: {self.refused}"}
        if model.n_x > MODES_CHECK_MAX_STATES:
            return {
                "checked": False,
                "message": f"not checked: {model.n_x} states, above {MODES_CHECK_MAX_STATES}; run mgflow modes on "
                "the optimal case (--write-case)",
            }
        try:
            sigma = _rightmost(model, case.with_values(settings))
        except ConvergenceError as error:
            return {"checked": False, "message": f"no power flow to take the modes at: {error}"}
        status = verdict(sigma)
        try:  # where the case's own settings put it: what the optimum moved
            own: float | None = _rightmost(model, case)
        except ConvergenceError:
            own = None
        return {
            "checked": True,
            "max_real_part": sigma,
            "stable": status == "stable",
            "status": status,
            "case_max_real_part": own,
        }


def _rightmost(model: Model, case: Case) -> float:
    """The rightmost mode of ``case`` (its loads and droop settings) on ``model``."""
    x, z = power_flow_point(model, accurate_power_flow(case))
    return rightmost_real_part(model, x, z, _parameters(model, case))


def _parameters(model: Model, case: Case) -> FloatArray:
    """The model's parameters for ``case``: its power loads and its droop settings."""
    p = model.p_nominal.copy()
    index = model.parameter_index
    kw = 1e3 / model.net.s_base_va
    for load in case.loads:
        if f"{load['id']}.p_pu" in index:
            p[index[f"{load['id']}.p_pu"]] = float(load.get("p_kw") or 0.0) * kw
            p[index[f"{load['id']}.q_pu"]] = float(load.get("q_kvar") or 0.0) * kw
    units = {dg["id"]: dg for dg in case.dgs}
    ids = model.net.units.ids
    kp = np.array([units[i]["kp"] for i in ids], dtype=float)
    kq = np.array([units[i]["kq"] for i in ids], dtype=float)
    v_set = np.array([units[i]["v_set_pu"] for i in ids], dtype=float)
    return model.with_droop(p, kp, kq, v_set)


def stability_at(case: Case, settings: list[tuple[str, str, float]]) -> dict[str, Any] | None:
    """The rightmost mode of ``case`` run with these droop settings (a model built for it)."""
    return StabilityCheck(case).at(case, settings)


def enforce_damping(
    case: Case,
    problem: OpfProblem,
    first: OpfResult,
    margin: float,
    resolve: Callable[[FloatArray, Mapping[str, FloatArray]], OpfResult],
    pinned: Callable[[FloatArray], OpfResult],
) -> OpfResult:
    """The EOPF optimum with the stability margin, by cutting planes from ``first``.

    Cutting planes linearise sigma at an optimum that may lie far from the stable region
    (an unstable optimum at +53 1/s): their cut can exclude every point. When they end
    without a result that meets the margin and the case's own settings meet it (with every
    other constraint), the best point found on the segment from those settings towards
    the first optimum is returned instead: never worse than the case's own settings, and
    never "infeasible" when a known point is feasible."""
    try:
        model = build_model(case)
    except CaseError as error:
        raise CaseError(
            f"opf.min_damping_per_s needs the time-domain model: {error.message}", *_where(error)
        ) from error
    try:
        result = _cutting_planes(case, model, problem, first, margin, resolve)
        if not (result.optimal and result.stability and result.stability["met"]):
            result = _fallback(case, model, problem, first, result, margin, pinned)
    except ConvergenceError as error:
        return replace(first, status="failed", message=f"the stability check needs a power flow that failed: {error}")
    try:  # where the case's own settings put it: what the optimum moved
        own: float | None = _rightmost(model, case)
    except ConvergenceError:
        own = None
    return replace(result, stability={**(result.stability or {}), "case_max_real_part": own})


def _fallback(
    case: Case,
    model: Model,
    problem: OpfProblem,
    first: OpfResult,
    failed: OpfResult,
    margin: float,
    pinned: Callable[[FloatArray], OpfResult],
) -> OpfResult:
    own = _own_decisions(problem)
    sigma_own = spectral_abscissa(case, model, problem, own)
    if sigma_own > -margin:
        return failed
    start = pinned(own)
    if not start.optimal:
        return failed
    target = first.warm["x"][problem.decision_slice]
    low, high = 0.0, 1.0  # the fraction of the way to the first optimum known to meet the margin
    for _ in range(BISECTIONS):
        middle = 0.5 * (low + high)
        if spectral_abscissa(case, model, problem, own + middle * (target - own)) <= -margin:
            low = middle
        else:
            high = middle
    best, best_t, best_sigma = start, 0.0, sigma_own
    if low > 0.0:
        candidate = pinned(own + low * (target - own))
        if candidate.optimal and candidate.objective < best.objective:
            best, best_t = candidate, low
            best_sigma = spectral_abscissa(case, model, problem, own + low * (target - own))
    message = (
        f"the cutting planes ended without meeting the margin ({failed.message}); returned the best point on the "
        f"way from the case's own settings (rightmost mode {sigma_own:.4g} 1/s) to the unconstrained optimum, "
        f"{100 * best_t:.1f} % of the way"
    )
    stability = {
        "min_damping_per_s": margin,
        "max_real_part": best_sigma,
        "met": True,
        "cuts": (failed.stability or {}).get("cuts", 0),
        "fallback": True,
        "fraction_to_optimum": best_t,
    }
    return replace(best, message=message, stability=stability).warned(message)


def _own_decisions(problem: OpfProblem) -> FloatArray:
    units = problem.net.units
    return np.concatenate([units.kp_rad_s_w / problem.kp_ref, units.kq_v_var / problem.kq_ref, units.v_set_pu])


def _cutting_planes(
    case: Case,
    model: Model,
    problem: OpfProblem,
    first: OpfResult,
    margin: float,
    resolve: Callable[[FloatArray, Mapping[str, FloatArray]], OpfResult],
) -> OpfResult:
    result = first
    sl = problem.decision_slice
    d = result.warm["x"][sl]
    sigma = spectral_abscissa(case, model, problem, d)
    history = [sigma]
    cuts: list[FloatArray] = []
    while sigma > -margin and len(cuts) < problem.n_cuts:
        gradient = np.zeros(len(d))
        for j in range(len(d)):
            step = np.zeros(len(d))
            step[j] = GRADIENT_STEP * max(1.0, abs(d[j]))
            up = spectral_abscissa(case, model, problem, d + step)
            down = spectral_abscissa(case, model, problem, d - step)
            gradient[j] = (up - down) / (2.0 * step[j])
        # sigma + g . (d' - d) <= -OVERSHOOT margin  <=>  g . d' <= g . d - sigma - OVERSHOOT margin
        cuts.append(np.concatenate([gradient, [gradient @ d - sigma - OVERSHOOT * margin]]))
        result = resolve(np.array(cuts), result.warm)
        if not result.optimal:
            if result.status == "infeasible":
                result = replace(
                    result,
                    message=f"no droop settings within the bounds reach the stability margin; the rightmost "
                    f"mode of the last optimum is at {sigma:.4g} 1/s, -{margin:g} is required",
                )
            break
        d = result.warm["x"][sl]
        sigma = spectral_abscissa(case, model, problem, d)
        history.append(sigma)
    met = sigma <= -margin
    stability = {
        "min_damping_per_s": margin,
        "max_real_part": sigma,
        "met": bool(met and result.optimal),
        "cuts": len(cuts),
        "max_real_part_history": history,
    }
    result = replace(result, stability=stability)
    if result.optimal and not met:
        result = replace(
            result,
            status="failed",
            message=f"the stability margin is not met after {len(cuts)} cuts: the rightmost mode has a real part of "
            f"{sigma:.4g} 1/s, above -{margin:g}",
        )
    return result


def _where(error: CaseError) -> tuple[str | None, str | None, str | None, str | None]:
    return error.file, error.table, error.row, error.key
