"""In CasADi's VM ($MGFLOW_COMPILE_OPT=vm) Newton's products Phi v take the one-direction
tangent rather than the block tangent's first lane (the VM evaluates all its lanes): the
same operations, so the same bits, and a solve there finds what it found on the block."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import droop_2dg_data

import mgflow
from mgflow.periodic.run import prepare
from mgflow.periodic.steps import BLOCK


def test_a_vm_product_is_the_block_tangents_first_lane_to_the_bit(monkeypatch: pytest.MonkeyPatch) -> None:
    """droop_2dg: the segmented map with a held sample and a carrier locked to its unit's
    angle (the VM's droop islands), at the power flow and off it, along random directions."""
    monkeypatch.setenv("MGFLOW_COMPILE_OPT", "vm")
    prep = prepare(mgflow.Case.from_dict(droop_2dg_data()))
    rng = np.random.default_rng(5)
    for x in (prep.x_pf, prep.x_pf + 1e-3 * rng.standard_normal(len(prep.x_pf))):
        v = rng.standard_normal(len(x))
        block = np.zeros((len(x), BLOCK))
        block[:, 0] = v
        x_t, images = prep.compiled["block_tangent"](x, prep.model.p_nominal, block)
        period, image = prep.problem.tangent(x, v)
        assert period.tobytes() == np.asarray(x_t, dtype=float).ravel().tobytes()
        assert image.tobytes() == np.asarray(images, dtype=float)[:, 0].tobytes()
