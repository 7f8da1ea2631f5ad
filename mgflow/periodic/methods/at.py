"""Aprille & Trick (thesis eq. 2.7-2.13): Phi as the product of the integrator's step
Jacobians along the orbit, the exact Jacobian of the discrete period map. The steps'
Jacobians, switching instants that follow their samples included, are multiplied a carrier
period at a time in compiled code and the m_f carriers' matrices here (``carriers``):
one period of the state and n directions through it an iteration."""

from __future__ import annotations

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Machinery, shooting_with
from mgflow.periodic.methods.carriers import carrier_product


def transition(m: Machinery, x: FloatArray) -> FloatArray:
    return carrier_product(m, x, "exact")


solve = shooting_with(transition, lambda m, x: (1.0, len(x)))
