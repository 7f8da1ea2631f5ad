"""Enhanced numerical differentiation (thesis ch. 2.1.4): where the orbit has half-wave
symmetry, x(t + T/2) = S x(t) (S = -1 on the states that rotate, +1 on the others, angles
half a turn on), the periodicity P(x) = x is solved as P_{T/2}(x) = S x, each column of
the half-period map's Jacobian from half a period integrated: (n + 1)/2 periods an
iteration. The full Phi is (S Phi_{T/2})^2, its multipliers the squares of S Phi_{T/2}'s.

Symmetry is tested before (``symmetry``): no switched bridge (one sample a carrier makes
even harmonics: 0.45 % of the fundamental at order 2 on pss_3dg), a whole number of
carriers in half a period, and every state of the half-period map from the power-flow
point flipped or kept to SYMMETRY_TOL; and after: the orbit found is checked over the
full period.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mgflow.errors import CaseError, ConvergenceError
from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Linearised, Machinery, dense_newton
from mgflow.periodic.methods.nd import map_jacobian
from mgflow.periodic.shooting import NewtonReport

SYMMETRY_TOL = 1e-6  # relative to the largest state, after half a period from the power flow


def symmetry(m: Machinery, x: FloatArray, switched: bool) -> tuple[FloatArray | None, str]:
    """S on the full state, or None and why the case has no half-wave symmetry."""
    if switched:
        return None, (
            "its switched bridges sample once a carrier period (regular sampling), which breaks "
            "half-wave symmetry (even harmonics in the spectrum)"
        )
    if m.m_f % 2:
        return None, f"half a period is not a whole number of its m_f = {m.m_f} carrier periods"
    half = m.run("half_period", [(x, m.p)])[0][0].ravel()
    half[m.problem.angle_states] -= math.pi
    scale = max(1.0, float(np.max(np.abs(x))))
    kept, flipped = np.abs(half - x) <= SYMMETRY_TOL * scale, np.abs(half + x) <= SYMMETRY_TOL * scale
    neither = np.flatnonzero(~kept & ~flipped)
    if len(neither):
        return None, (
            f"{len(neither)} states are neither kept nor flipped over half a period from the power flow "
            f"(to {SYMMETRY_TOL:g} of the largest), e.g. state {int(neither[0])}"
        )
    return np.where(flipped & ~kept, -1.0, 1.0), ""


def setup(m: Machinery) -> Machinery:
    """The machinery with the case's half-wave symmetry read at the power flow (or why it has none)."""
    s, why = symmetry(m, m.x_pf, m.switched)
    return dataclasses.replace(m, symmetry=s, half_wave=why)


def _reduced(m: Machinery, s: FloatArray) -> FloatArray:
    red = m.problem.reduction
    return np.asarray((s[:, None] * red.basis.toarray())[red.kept], dtype=float)


def solve(m: Machinery, x0: FloatArray, tol: float, max_iter: int) -> NewtonReport:
    if m.symmetry is None:
        raise CaseError(f"--method end needs half-wave symmetry, which this case lacks: {m.half_wave}")
    s = m.symmetry
    s_kept = _reduced(m, s)
    problem = m.problem

    def residual(x: FloatArray) -> FloatArray:
        r = m.run("half_period", [(x, m.p)])[0][0].ravel() - s * x
        r[problem.angle_states] -= math.pi
        return np.asarray(r[problem.reduction.kept], dtype=float)

    def linearise(x: FloatArray) -> Linearised:
        phi_half, periods = map_jacobian(m, x, "half_period")
        return Linearised(phi_half - s_kept, phi_half, periods / 2.0, 0)

    report = dense_newton(problem, x0, tol, max_iter, linearise, residual, residual_cycles=0.5)
    if report.converged:
        closing = float(np.max(np.abs(problem.residual(report.x0, problem.period(report.x0)))))
        if closing > 10.0 * max(tol, 1e-12):
            raise ConvergenceError(
                f"--method end: the half-period orbit does not close over the full period "
                f"(max |P(x0) - x0| = {closing:.3e}): the case is not half-wave symmetric"
            )
    return report


def multipliers(m: Machinery, x: FloatArray, phi_half: FloatArray | None) -> np.ndarray:
    assert m.symmetry is not None
    if phi_half is None:
        phi_half, _ = map_jacobian(m, x, "half_period")
    mu = np.linalg.eigvals(_reduced(m, m.symmetry) @ phi_half) ** 2
    return mu[np.argsort(-np.abs(mu), kind="stable")]
