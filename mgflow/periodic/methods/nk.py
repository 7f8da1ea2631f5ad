"""Newton-Krylov (``shooting``): GMRES on products Phi v, preconditioned by the averaged
model's monodromy; the leading multipliers by block Jacobi-Davidson."""

from __future__ import annotations

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Machinery, Spectrum
from mgflow.periodic.shooting import NewtonReport, floquet, newton


def solve(m: Machinery, x0: FloatArray, tol: float, max_iter: int) -> NewtonReport:
    return newton(m.problem, x0, tol, max_iter)


def spectrum(m: Machinery, report: NewtonReport, count: int) -> Spectrum:
    """The ``count`` largest multipliers at the orbit, by block iteration on Phi v."""
    multipliers, products, residual = floquet(m.problem, report.x0, count)
    return Spectrum(multipliers, products, residual)
