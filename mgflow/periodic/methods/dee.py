"""Discrete exponential expansion (thesis eq. 2.26-2.27): Phi ~ prod exp(F_m dt_m), F_m
the Jacobian of the vector field at each step's midpoint, frozen over the step, with the
flow's jumps where a switching instant that follows its sample moves (``period_map``'s
dee step). It approximates the continuous system's monodromy matrix, not the discrete
map's Jacobian: Newton on it converges linearly, at the rate of its distance to the map's
(the thesis's least exact method); its multipliers are the continuous system's to
O(dt^2)."""

from __future__ import annotations

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Linearised, Machinery, dense_newton, periodicity
from mgflow.periodic.methods.carriers import carrier_product
from mgflow.periodic.shooting import NewtonReport


def transition(m: Machinery, x: FloatArray) -> FloatArray:
    return carrier_product(m, x, "dee")


def solve(m: Machinery, x0: FloatArray, tol: float, max_iter: int) -> NewtonReport:
    def linearise(x: FloatArray) -> Linearised:
        phi = transition(m, x)
        return Linearised(periodicity(phi), phi, 1, len(x))

    return dense_newton(m.problem, x0, tol, max_iter, linearise)
