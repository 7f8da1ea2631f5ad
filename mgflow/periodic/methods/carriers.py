"""Phi as the product of the m_f carrier periods' transition matrices C_c, each formed at
the state its carrier starts from (one period integrated first) by a step tangent carried
through that carrier: independent tasks, a carrier and BLOCK columns each."""

from __future__ import annotations

import numpy as np

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Machinery
from mgflow.periodic.period_map import BLOCK


def carrier_product(m: Machinery, x: FloatArray, kind: str) -> FloatArray:
    """Phi on the kept states, C_{m_f - 1} ... C_0 applied to the reduction's basis; ``kind``
    the step tangent (``period_map.step_tangent``)."""
    red = m.problem.reduction
    starts = m.carrier_starts(x)
    n = len(x)
    eye = np.eye(n)
    blocks = [eye[:, first : first + BLOCK] for first in range(0, n, BLOCK)]
    blocks = [np.hstack([b, np.zeros((n, BLOCK - b.shape[1]))]) for b in blocks]
    calls = [
        (np.hstack([start[:, None], block]), c * m.carrier_s, m.p) for c, start in enumerate(starts) for block in blocks
    ]
    outputs = m.run(f"carrier_{kind}", calls)
    product = red.basis.toarray()
    for c in range(len(starts)):
        parts = [outputs[c * len(blocks) + b][0][:, 1:] for b in range(len(blocks))]
        product = np.hstack(parts)[:, :n] @ product
    return np.asarray(product[red.kept], dtype=float)
