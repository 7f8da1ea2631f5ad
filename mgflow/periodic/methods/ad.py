"""Direct approximation (thesis eq. 2.20-2.25): the linearised system integrated along the
orbit from each unit perturbation U_k, the directions carried through the period beside
the state, BLOCK at a time (independent tasks).

The linearised system is integrated by the same RK4 steps on the same pieces, with each
switching instant moving with the sample it follows; RK4 applied to the linearised
equation along its own stages is the derivative of the RK4 step, so this Phi is the
discrete map's Jacobian to round-off (as Aprille & Trick's, which forms it by carrier
products instead): AD has no truncation error of its own against the map it solves.
"""

from __future__ import annotations

import numpy as np

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Machinery, padded_blocks, shooting_with


def transition(m: Machinery, x: FloatArray) -> FloatArray:
    red = m.problem.reduction
    basis = red.basis.toarray()
    n_kept = basis.shape[1]
    outputs = m.run("block_tangent", [(x, m.p, block) for block in padded_blocks(basis)])
    images = np.hstack([out[1] for out in outputs])[:, :n_kept]
    return np.asarray(images[red.kept], dtype=float)


solve = shooting_with(transition, lambda m, x: (0.0, len(m.problem.reduction.kept)))
