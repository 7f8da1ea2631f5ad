"""A balanced network through the phase-coordinate path equals the positive-sequence power
flow (issue 23's truth, to 1e-10), on the shipped grid feeder and on random radial feeders."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.case.model import Case
from mgflow.errors import CaseError
from mgflow.network import compile_network
from mgflow.unbalanced import newton
from mgflow.unbalanced.balanced import ROTATION, phase_equations

CASES = Path(__file__).resolve().parents[1] / "cases"


def _grid_feeder_without_voltage_control() -> dict[str, Any]:
    """The shipped grid feeder less what the phase path does not take yet (its pv source and
    droop unit): slack, pq source, power/exponential/frequency/impedance loads, a shunt."""
    data: dict[str, Any] = yaml.safe_load((CASES / "grid_feeder.yaml").read_text())
    data["sources"] = [s for s in data["sources"] if s["kind"] != "pv"]
    data.pop("dgs")
    return data


def _assert_positive_sequence_equal(data: dict[str, Any]) -> None:
    case = Case.from_dict(data)
    balanced = mgflow.solve(case, tol=1e-12)
    eq, nodes = phase_equations(compile_network(case))
    v0 = np.tile(ROTATION, eq.v_base_v.size // 3) * eq.v_base_v  # the flat start
    sol = newton.solve(eq, v0, 1e-13, 20)
    for bus in balanced.buses:
        v_pu = bus["v_pu"] * np.exp(1j * np.deg2rad(bus["angle_deg"]))
        k = nodes.index[f"{bus['id']}.1"]
        phases = sol.v[k : k + 3] / eq.v_base_v[k : k + 3]
        np.testing.assert_allclose(phases, v_pu * ROTATION, rtol=0, atol=1e-10)


def test_grid_feeder_through_phase_coordinates_is_its_positive_sequence() -> None:
    _assert_positive_sequence_equal(_grid_feeder_without_voltage_control())


@settings(max_examples=25)
@given(st.integers(2, 30), st.integers(0, 2**31 - 1))
def test_random_radial_feeders_through_phase_coordinates(n_bus: int, seed: int) -> None:
    """Lines and loads sized so that 30 buses stay well inside the loadability limit."""
    rng = np.random.default_rng(seed)
    buses = [{"id": f"N{i}"} for i in range(n_bus)]
    lines = [
        {"id": f"L{i}", "from": f"N{int(rng.integers(0, i))}", "to": f"N{i}",
         "r_ohm": float(rng.uniform(0.002, 0.05)), "x_ohm": float(rng.uniform(0.002, 0.05)),
         "c_uf": float(rng.choice([0.0, rng.uniform(1, 20)]))}
        for i in range(1, n_bus)
    ]  # fmt: skip
    loads = [
        {"id": f"D{i}", "bus": f"N{i}", "p_kw": float(rng.uniform(0.5, 8)), "q_kvar": float(rng.uniform(-2, 4)),
         "alpha": float(rng.choice([0.0, 1.0, 2.0, rng.uniform(0, 2)])), "beta": float(rng.uniform(0, 3))}
        for i in range(1, n_bus)
    ]  # fmt: skip
    data = {
        "mgflow": 1, "name": "radial", "base": {"s_kva": 100, "v_kv": 0.4, "f_hz": 50},
        "buses": buses, "lines": lines, "loads": loads,
        "sources": [{"id": "G", "bus": "N0", "kind": "slack", "v_pu": float(rng.uniform(0.98, 1.05)),
                     "angle_deg": float(rng.uniform(-30, 30))}],
    }  # fmt: skip
    _assert_positive_sequence_equal(data)


def test_a_pv_source_is_refused_by_name() -> None:
    data = yaml.safe_load((CASES / "grid_feeder.yaml").read_text())
    data.pop("dgs")
    with pytest.raises(CaseError) as raised:
        phase_equations(compile_network(Case.from_dict(data)))
    assert (raised.value.table, raised.value.row, raised.value.key) == ("sources", "BAT3", "kind")
