"""Discrete exponential expansion (thesis eq. 2.26-2.27): Phi ~ prod exp(F_m dt_m), F_m
the Jacobian of the vector field at each step's midpoint, frozen over the step, with the
flow's jumps where a switching instant that follows its sample moves (``period_map``'s
dee step). It approximates the continuous system's monodromy matrix, not the discrete
map's Jacobian: Newton on it converges linearly, at the rate of its distance to the map's
(the thesis's least exact method); its multipliers are the continuous system's to
O(dt^2)."""

from __future__ import annotations

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Machinery, shooting_with
from mgflow.periodic.methods.carriers import carrier_product


def transition(m: Machinery, x: FloatArray) -> FloatArray:
    return carrier_product(m, x, "dee")


solve = shooting_with(transition, lambda m, x: (1.0, len(x)))
