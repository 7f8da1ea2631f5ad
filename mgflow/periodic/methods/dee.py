"""Discrete exponential expansion (thesis eq. 2.26-2.27): Phi ~ prod exp(F_m dt_m), F_m
the Jacobian of the vector field at each step's midpoint, frozen over the step, with the
flow's jumps where a switching instant that follows its sample moves (``period_map``'s
dee step). It approximates the continuous system's monodromy matrix, not the discrete
map's Jacobian (the thesis's least exact method; 3.7e-6 from it on pss_3dg, 1.3e-5 on
pss_9dg), so Newton on it contracts by about that much an iteration instead of squaring
(pss_9dg: 1.8e-6 to 2.2e-10, where AT reaches 4.1e-11); its multipliers are the continuous
system's to O(dt^2)."""

from __future__ import annotations

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Machinery, shooting_with
from mgflow.periodic.methods.carriers import carrier_product


def transition(m: Machinery, x: FloatArray) -> FloatArray:
    return carrier_product(m, x, "dee")


solve = shooting_with(transition, lambda m, x: (1.0, len(x)))
