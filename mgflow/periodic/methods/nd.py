"""Numerical differentiation (thesis eq. 2.14-2.19): a column of Phi from each period
integrated from a perturbed state, n + 1 periods an iteration.

The perturbation of column k is ND_STEP max(1, |x_k|) along the k-th kept state (the
eliminated states following it). A period's ten thousand steps leave the map a round-off
of about 1e-13 p.u., not the machine epsilon, and a forward difference's truncation
(eps |P''| / 2) and its round-off (1e-13 / eps) balance near eps = 1e-7: measured against
the exact Jacobian, Phi's error is 1.3e-7 (pss_3dg) and 9.7e-7 (hierarchical_12bus)
relative, against 2.4e-7 and 3.5e-6 at the square root of the machine epsilon. A
multiplier inherits that error times its condition number (hierarchical_12bus's largest,
in a cluster of nearly equal units: 3e-4). The periods are independent tasks.
"""

from __future__ import annotations

import numpy as np

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Machinery, shooting_with

ND_STEP = 1e-7


def steps_of(x_kept: FloatArray) -> FloatArray:
    return ND_STEP * np.maximum(1.0, np.abs(x_kept))


def map_jacobian(m: Machinery, x: FloatArray, period: str = "period") -> tuple[FloatArray, int]:
    """Phi on the kept states by forward differences of ``period`` (the period map, or the
    half-period one), and the periods integrated."""
    red = m.problem.reduction
    basis = red.basis.toarray()
    eps = steps_of(x[red.kept])
    points = [x] + [x + eps[k] * basis[:, k] for k in range(len(eps))]
    images = [out[0].ravel() for out in m.run(period, [(point, m.p) for point in points])]
    columns = [(images[k + 1] - images[0])[red.kept] / eps[k] for k in range(len(eps))]
    return np.column_stack(columns), len(points)


def transition(m: Machinery, x: FloatArray) -> FloatArray:
    return map_jacobian(m, x)[0]


solve = shooting_with(transition, lambda m, x: (len(m.problem.reduction.kept) + 1.0, 0))
