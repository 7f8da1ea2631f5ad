"""What a power flow that fails reports: the worst equation carries the mismatch its history
ends on, whether Newton stops at max_iter or its iterate leaves the numbers."""

from __future__ import annotations

import numpy as np
import pytest

import mgflow
from mgflow.case.model import Case
from mgflow.errors import ConvergenceError
from mgflow.pf.solve import worst_equation


def _overloaded_feeder(n_bus: int) -> dict[str, object]:
    """A 400 V radial feeder with several times the load its lines can carry, its loads
    exponential: an iterate whose |V| turns negative takes V^0.7 out of the reals (NaN)."""
    return {
        "mgflow": 1, "name": "overloaded", "base": {"s_kva": 100, "v_kv": 0.4, "f_hz": 50},
        "buses": [{"id": f"N{i}"} for i in range(n_bus)],
        "lines": [{"id": f"L{i}", "from": f"N{i - 1}", "to": f"N{i}", "r_ohm": 0.1, "x_ohm": 0.1}
                  for i in range(1, n_bus)],
        "loads": [{"id": f"D{i}", "bus": f"N{i}", "p_kw": 60.0, "q_kvar": 20.0,
                   "alpha": 0.7, "beta": 1.3} for i in range(1, n_bus)],
        "sources": [{"id": "G", "bus": "N0", "kind": "slack", "v_pu": 1.0}],
    }  # fmt: skip


@pytest.mark.parametrize("max_iter", [1, 50])
def test_the_worst_mismatch_reported_is_the_last_of_the_history(max_iter: int) -> None:
    """A diverged iterate once reported its largest finite entry (5e-15 p.u.) beside a
    history that ended on NaN."""
    with pytest.raises(ConvergenceError) as caught:
        mgflow.solve(Case.from_dict(_overloaded_feeder(12)), max_iter=max_iter)
    error = caught.value
    np.testing.assert_equal(error.worst_mismatch, error.mismatch_history[-1])
    assert np.isnan(error.mismatch_history[-1]) == (max_iter == 50)


def test_a_non_finite_entry_is_the_worst() -> None:
    assert worst_equation(np.array([1e-15, np.nan, 3.0, np.inf])) == 1
    assert worst_equation(np.array([1e-15, -4.0, 3.0])) == 1
