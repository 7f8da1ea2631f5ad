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

from collections.abc import Callable

import numpy as np

from mgflow.case.model import Case
from mgflow.dynamics.model import Model, accurate_power_flow, build_model, power_flow_point
from mgflow.dynamics.modes import modes_at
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
    return modes_at(model, x, z, model.with_droop(model.p_nominal, kp, kq, v_set)).max_real_part


def enforce_damping(
    case: Case,
    problem: OpfProblem,
    first: OpfResult,
    margin: float,
    resolve: Callable[[FloatArray, dict[str, FloatArray]], OpfResult],
) -> OpfResult:
    """The EOPF optimum with the stability margin, by cutting planes from ``first``."""
    try:
        model = build_model(case)
    except CaseError as error:
        raise CaseError(
            f"opf.min_damping_per_s needs the time-domain model: {error.message}", *_where(error)
        ) from error
    try:
        return _cutting_planes(case, model, problem, first, margin, resolve)
    except ConvergenceError as error:
        first.status, first.message = "failed", f"the stability check needs a power flow that failed: {error}"
        return first


def _cutting_planes(
    case: Case,
    model: Model,
    problem: OpfProblem,
    first: OpfResult,
    margin: float,
    resolve: Callable[[FloatArray, dict[str, FloatArray]], OpfResult],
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
                result.message = (
                    f"infeasible: no droop settings within the bounds reach the stability margin; the rightmost "
                    f"mode of the last optimum is at {sigma:.4g} 1/s, -{margin:g} is required"
                )
            break
        d = result.warm["x"][sl]
        sigma = spectral_abscissa(case, model, problem, d)
        history.append(sigma)
    met = sigma <= -margin
    result.stability = {
        "min_damping_per_s": margin,
        "max_real_part": sigma,
        "met": bool(met and result.optimal),
        "cuts": len(cuts),
        "max_real_part_history": history,
    }
    if result.optimal and not met:
        result.status = "failed"
        result.message = (
            f"the stability margin is not met after {len(cuts)} cuts: the rightmost mode has a real part of "
            f"{sigma:.4g} 1/s, above -{margin:g}"
        )
    return result


def _where(error: CaseError) -> tuple[str | None, str | None, str | None, str | None]:
    return error.file, error.table, error.row, error.key
