"""Loadability limit: pseudo-arc-length continuation of the power flow in lambda.

Unknowns y = (x, lambda), x the Newton unknowns. Predictor: along the unit tangent t of
the solution curve. Corrector: Newton on [F(x, lambda); t . (y - y_predicted)] = 0, which
passes the nose point where plain Newton in x fails. The loads are linear in lambda, so
dF/dlambda by a central difference is exact to round-off. Near the nose the step shrinks
until lambda_max is bracketed to the tolerance.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mgflow.case.model import Case
from mgflow.errors import ConvergenceError
from mgflow.network import FloatArray
from mgflow.pf.formulation import State
from mgflow.studies.sweep import LoadScaling, SweepPoint


@dataclass
class Curve:
    lam: list[float] = field(default_factory=list)
    states: list[State] = field(default_factory=list)
    upper: list[bool] = field(default_factory=list)  # before (True) or past the nose

    def add(self, lam: float, state: State, upper: bool) -> None:
        self.lam.append(lam)
        self.states.append(state)
        self.upper.append(upper)


@dataclass(frozen=True)
class Loadability:
    lambda_max: float
    curve: Curve
    steps: int

    def rows(self, bus_ids: Sequence[str]) -> list[dict[str, Any]]:
        """The P-V curve, a row per point: lambda, branch (upper/lower), |V| of each bus
        (the network buses come first among the nodes)."""
        out = []
        for lam, state, upper in zip(self.curve.lam, self.curve.states, self.curve.upper, strict=True):
            row: dict[str, Any] = {"lambda": lam, "branch": "upper" if upper else "lower"}
            row |= {f"{bus}.v_pu": float(state.vm_pu[k]) for k, bus in enumerate(bus_ids)}
            out.append(row)
        return out


class _Augmented:
    def __init__(self, scaling: LoadScaling, like: State) -> None:
        self.scaling = scaling
        self.form = scaling.form
        self.like = like

    def residual(self, x: FloatArray, lam: float) -> FloatArray:
        self.scaling.set(lam)
        return self.form.residual(self.form.unpack(x, self.like))

    def d_lambda(self, x: FloatArray, lam: float, h: float = 1e-3) -> FloatArray:
        return (self.residual(x, lam + h) - self.residual(x, lam - h)) / (2 * h)

    def jacobian(self, x: FloatArray, lam: float) -> sp.csc_array:
        self.scaling.set(lam)
        return self.form.jacobian(self.form.unpack(x, self.like))

    def tangent(self, x: FloatArray, lam: float, previous: FloatArray) -> FloatArray:
        """Unit tangent of F(x, lambda) = 0, oriented like ``previous``."""
        jac = self.jacobian(x, lam)
        border = sp.csr_array(previous.reshape(1, -1))
        matrix = sp.vstack([sp.hstack([jac, sp.csc_array(self.d_lambda(x, lam).reshape(-1, 1))]), border], format="csc")
        rhs = np.zeros(len(previous))
        rhs[-1] = 1.0
        t = spla.spsolve(matrix, rhs)
        t /= np.linalg.norm(t)
        return t if t @ previous > 0 else -t

    def correct(self, y_pred: FloatArray, t: FloatArray, tol: float, max_iter: int = 15) -> FloatArray | None:
        y = y_pred.copy()
        for _ in range(max_iter):
            x, lam = y[:-1], float(y[-1])
            f = np.concatenate([self.residual(x, lam), [t @ (y - y_pred)]])
            if np.max(np.abs(f)) <= tol:
                return y
            jac = self.jacobian(x, lam)
            matrix = sp.vstack(
                [sp.hstack([jac, sp.csc_array(self.d_lambda(x, lam).reshape(-1, 1))]), sp.csr_array(t.reshape(1, -1))],
                format="csc",
            )
            try:
                y = y - spla.spsolve(matrix, f)
            except RuntimeError:
                return None
            if not np.all(np.isfinite(y)):
                return None
        return None


def loadability(
    scaling: LoadScaling,
    start: State,
    lam0: float,
    *,
    step: float = 0.05,
    lambda_tol: float = 1e-4,
    tol: float = 1e-9,
    past_nose: int = 10,
    max_steps: int = 2000,
) -> Loadability:
    """Trace the solution curve from the converged (start, lam0) through the nose point.

    lambda_max is bracketed to ``lambda_tol``; ``past_nose`` further steps trace the lower
    branch of the P-V curve. Raises ConvergenceError when the curve cannot be followed.
    """
    aug = _Augmented(scaling, start)
    form = scaling.form
    y = np.concatenate([form.pack(start), [lam0]])
    seed = np.zeros(len(y))
    seed[-1] = 1.0
    t = aug.tangent(y[:-1], lam0, seed)
    curve = Curve()
    curve.add(lam0, start, True)
    h, steps, beyond = step, 0, 0
    best = lam0
    nose_found = False
    while steps < max_steps:
        steps += 1
        candidate = aug.correct(y + h * t, t, tol)
        if candidate is None:
            h /= 2
            if h < 1e-10:
                raise ConvergenceError(f"the continuation could not follow the curve past lambda {y[-1]:.6f}")
            continue
        t_new = aug.tangent(candidate[:-1], float(candidate[-1]), t)
        turning = t[-1] > 0 >= t_new[-1] and not nose_found
        # Between two points h apart around the nose, lambda_max exceeds both by at most
        # |lambda''| h^2 / 8, and |lambda''| ~ |change of t_lambda| / h.
        if turning and abs(t_new[-1] - t[-1]) * h / 8 > lambda_tol:
            h /= 4  # bracket the nose more finely: redo the step from y
            continue
        y, t = candidate, t_new
        lam = float(y[-1])
        best = max(best, lam)
        state = form.unpack(y[:-1], start)
        if turning:
            nose_found = True
            h = step
        curve.add(lam, state, not nose_found)
        if nose_found:
            beyond += 1
            if beyond >= past_nose or lam < lam0:
                break
    if not nose_found:
        raise ConvergenceError(f"no nose point found in {max_steps} continuation steps (lambda reached {best:.6f})")
    return Loadability(best, curve, steps)


def loadability_after(case: Case, load_ids: Sequence[str] | None, points: Sequence[SweepPoint]) -> Loadability:
    """The loadability limit past a sweep, from its last converged point, stepping as the
    sweep did."""
    last = next((p for p in reversed(points) if p.result is not None), None)
    if last is None or last.result is None or last.result.state is None:
        raise ConvergenceError("no point of the sweep converged: the continuation has nowhere to start")
    step = (points[-1].lam - points[0].lam) / (len(points) - 1) if len(points) > 1 else 0.05
    return loadability(LoadScaling(case, load_ids), last.result.state, last.lam, step=max(0.01, step))
