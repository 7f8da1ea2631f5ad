"""Phi as the product of the m_f carrier periods' transition matrices C_c, each formed at
the state its carrier starts from (one period integrated first) by a step tangent carried
through that carrier: independent tasks, a carrier and BLOCK columns each."""

from __future__ import annotations

import numpy as np

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Machinery, padded_blocks


def carrier_matrices(m: Machinery, starts: list[FloatArray], kind: str, columns: FloatArray) -> list[FloatArray]:
    """C_c @ columns for each carrier c from the state ``starts[c]``; ``kind`` the step
    tangent (``period_map.step_tangent``)."""
    blocks = padded_blocks(columns)
    calls = [(np.hstack([x[:, None], block]), c * m.carrier_s, m.p) for c, x in enumerate(starts) for block in blocks]
    outputs = m.run(f"carrier_{kind}", calls)
    width = columns.shape[1]
    return [
        np.hstack([outputs[c * len(blocks) + b][0][:, 1:] for b in range(len(blocks))])[:, :width]
        for c in range(len(starts))
    ]


def carrier_product(m: Machinery, x: FloatArray, kind: str) -> FloatArray:
    """Phi on the kept states, C_{m_f - 1} ... C_0 applied to the reduction's basis."""
    red = m.problem.reduction
    product = red.basis.toarray()
    for matrix in carrier_matrices(m, m.carrier_starts(x), kind, np.eye(len(x))):
        product = matrix @ product
    return np.asarray(product[red.kept], dtype=float)
