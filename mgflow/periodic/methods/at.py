"""Aprille & Trick (thesis eq. 2.7-2.13): Phi as the product of the integrator's step
Jacobians along the orbit, the exact Jacobian of the discrete period map. The steps'
Jacobians, switching instants that follow their samples included, are multiplied a carrier
period at a time in compiled code and the m_f carriers' matrices here (``carriers``):
one period of the state and n directions through it an iteration."""

from __future__ import annotations

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Linearised, Machinery, dense_newton, periodicity
from mgflow.periodic.methods.carriers import carrier_product
from mgflow.periodic.shooting import NewtonReport


def transition(m: Machinery, x: FloatArray) -> FloatArray:
    return carrier_product(m, x, "exact")


def solve(m: Machinery, x0: FloatArray, tol: float, max_iter: int) -> NewtonReport:
    def linearise(x: FloatArray) -> Linearised:
        phi = transition(m, x)
        return Linearised(periodicity(phi), phi, 1, len(x))

    return dense_newton(m.problem, x0, tol, max_iter, linearise)
