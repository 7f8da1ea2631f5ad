"""validate reaches pss_9dg's steady state, and an integration that gives up says which of
its two usual causes the model points to (growth, or steps short for accuracy)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CASES

import mgflow
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.modes import operating_point_modes
from mgflow.dynamics.simulate import initial_point, simulate
from mgflow.dynamics.validate import TOLERANCES, validate
from mgflow.errors import ConvergenceError


def test_validate_reaches_the_power_flow_of_pss_9dg() -> None:
    """It gave up at 16 ms (IDA_TOO_MUCH_WORK): BDF2 at rtol 1e-10 resolved the 4-11 kHz
    resonances the flat start excites with 6e-8 s steps. About 12 s."""
    result = validate(mgflow.load_case(CASES / "pss_9dg.yaml"))
    assert result.passed
    assert all(result.max_error[key] <= tol for key, tol in TOLERANCES.items())
    assert result.max_derivative < 1e-9


def test_steps_short_for_accuracy_are_named_as_such_on_a_stable_case() -> None:
    model = build_model(mgflow.load_case(CASES / "pss_9dg.yaml"))
    assert operating_point_modes(model).status == "stable"
    x, z = initial_point(model, "flat")
    with pytest.raises(ConvergenceError) as caught:
        simulate(model, 0.01, x0=x, z0=z, dt_out_s=0.01, rtol=1e-10, atol=1e-12, max_steps=5000)
    message = str(caught.value)
    assert "IDA_TOO_MUCH_WORK" in message and "the operating point is stable" in message
    assert "short for accuracy" in message and "rtol 1e-10" in message and "grows" not in message
    assert "5000 steps averaging under 2e-06 s" in message  # the 0.01 s over the budget
    assert "(its fastest lightly damped mode: 11297 Hz)" in message  # the PCC's, -591 +- 7.1e4j 1/s


def test_a_growing_solution_is_named_unstable_with_its_rightmost_mode() -> None:
    case = mgflow.load_case(CASES / "droop_12bus.yaml")
    case = case.with_values([("DG3", "kp", case.dgs[2]["kp"] * 300.0)])
    model = build_model(case)
    growth = operating_point_modes(model).max_real_part
    assert growth > 0.0
    x, z = initial_point(model, "pf")
    x[model.state_index["DG3.p_pu"]] += 1e-3
    with pytest.raises(ConvergenceError) as caught:
        simulate(model, 200.0 / growth, x0=x, z0=z, dt_out_s=1.0)
    message = str(caught.value)
    assert "the operating point is unstable" in message and f"{growth:.4g} 1/s" in message
    assert "short for accuracy" not in message
    assert np.isfinite(growth)
