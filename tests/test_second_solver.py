"""The Newton solver against an independent implementation (tests/reference_solver.py)."""

from __future__ import annotations

import numpy as np
from conftest import make_case
from reference_solver import solve_reference

import mgflow


def _complex_voltages(result):
    return np.array([b["v_pu"] * np.exp(1j * np.radians(b["angle_deg"])) for b in result.buses])


def _agree(case):
    result = mgflow.solve(case, tol=1e-11)
    ref = solve_reference(case)
    assert [b["id"] for b in result.buses] == ref.node_ids
    assert np.max(np.abs(_complex_voltages(result) - ref.v)) < 1e-8
    assert abs(result.frequency_hz / case.base["f_hz"] - ref.nu) < 1e-8
    for dg in result.dgs:
        assert abs(dg["p_kw"] - ref.p_dg_kw[dg["id"]]) / case.base["s_kva"] < 1e-8
        assert abs(dg["q_kvar"] - ref.q_dg_kvar[dg["id"]]) / case.base["s_kva"] < 1e-8
    if result.secondary:
        for bus, value in result.secondary["u_v"].items():
            assert abs(value - ref.u_v[bus]) < 1e-8


def test_every_shipped_case_agrees_with_the_reference_solver(shipped_case):
    _agree(shipped_case)


def test_mixed_droop_and_hierarchical_units_agree():
    case = mgflow.load_case("cases/hierarchical_12bus.yaml")
    data = case.to_dict()
    data["dgs"][4]["control"] = "droop"
    data["dgs"][4]["p_set_kw"] = 3.0
    data["secondary"]["voltage"][2]["dgs"] = ["DG4"]
    _agree(mgflow.Case.from_dict(data))


def test_frequency_dependent_loads_and_shunts_in_a_droop_island_agree():
    case = make_case(
        buses=[{"id": "A"}, {"id": "B", "gs_kw": 0.2, "bs_kvar": 0.5}, {"id": "C"}],
        lines=[
            {"id": "L1", "from": "A", "to": "B", "r_ohm": 0.3, "l_mh": 1.0, "c_uf": 20},
            {"id": "L2", "from": "B", "to": "C", "r_ohm": 0.2, "x_ohm": 0.4},
        ],
        loads=[
            {"id": "F", "bus": "B", "p_kw": 3, "q_kvar": 1.5, "alpha": 1.2, "beta": 2.5, "kpf": 2.0, "kqf": -1.5},
            {"id": "Z", "bus": "C", "r_ohm": 30, "l_mh": 40},
        ],
        dgs=[
            {"id": "G1", "bus": "A", "control": "droop", "kp": 2e-5, "kq": 1e-3, "feeder": {"r_ohm": 0.1, "l_mh": 1.2}},
            {"id": "G2", "bus": "C", "control": "droop", "kp": 1e-5, "kq": 2e-3, "v_set_pu": 1.01, "p_set_kw": 0.5},
        ],
    )
    _agree(case)
