"""Physical invariants of every solution."""

from __future__ import annotations

import cmath
import math

import pytest
from conftest import CASES

import mgflow


def test_generation_equals_loads_plus_losses(shipped_case):
    result = mgflow.solve(shipped_case, tol=1e-11)
    totals = result.totals
    balance = totals["generation_kw"] - totals["load_kw"] - totals["loss_kw"] - totals["shunt_kw"]
    assert abs(balance) / shipped_case.base["s_kva"] < 1e-9


@pytest.mark.parametrize("name", ["lab_3dg.yaml", "hierarchical_12bus.yaml", "droop_12bus.yaml"])
def test_each_line_loss_is_i_squared_r_from_the_reported_voltages(name):
    case = mgflow.load_case(CASES / name)
    result = mgflow.solve(case, tol=1e-11)
    z_base = case.base["v_kv"] ** 2 * 1e3 / case.base["s_kva"]
    w = 2 * math.pi * result.frequency_hz
    v = {b["id"]: b["v_pu"] * cmath.exp(1j * math.radians(b["angle_deg"])) for b in result.buses}
    for line in case.lines:
        z_pu = complex(line["r_ohm"], w * line["l_mh"] * 1e-3) / z_base
        current = (v[line["from"]] - v[line["to"]]) / z_pu
        reported = next(row for row in result.lines if row["id"] == line["id"])
        expected_kw = abs(current) ** 2 * z_pu.real * case.base["s_kva"]
        assert reported["loss_kw"] == pytest.approx(expected_kw, rel=1e-9, abs=1e-12)
        assert reported["p_from_kw"] + reported["p_to_kw"] == pytest.approx(expected_kw, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("name", ["droop_12bus.yaml", "hierarchical_12bus.yaml"])
def test_active_power_shares_in_inverse_ratio_of_the_droop_gains(name):
    case = mgflow.load_case(CASES / name)
    result = mgflow.solve(case, tol=1e-12)
    kp = {dg["id"]: dg["kp"] for dg in case.dgs}
    p = {dg["id"]: dg["p_kw"] for dg in result.dgs}
    for a in kp:
        for b in kp:
            assert p[a] / p[b] == pytest.approx(kp[b] / kp[a], rel=1e-10)


def test_hierarchical_control_restores_the_frequency_and_the_pcc_voltages():
    case = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    result = mgflow.solve(case)
    assert result.frequency_hz == case.base["f_hz"]
    for controller in case.secondary["voltage"]:
        assert result.buses[controller["bus"]]["v_pu"] == pytest.approx(controller["v_ref_pu"], abs=1e-8)


def test_droop_control_lowers_the_frequency_and_the_voltages():
    hier = mgflow.solve(mgflow.load_case(CASES / "hierarchical_12bus.yaml"))
    droop = mgflow.solve(mgflow.load_case(CASES / "droop_12bus.yaml"))
    assert droop.frequency_hz < 50.0
    for bus in ("B3", "B4", "B6", "B9", "B11", "B12"):
        assert droop.buses[bus]["v_pu"] < hier.buses[bus]["v_pu"]
    # The pv bus holds its voltage either way.
    assert droop.buses["B10"]["v_pu"] == pytest.approx(hier.buses["B10"]["v_pu"], abs=1e-12)


def test_identical_units_on_one_bus_share_equally():
    result = mgflow.solve(mgflow.load_case(CASES / "hierarchical_12bus.yaml"))
    assert result.dgs["DG1"]["q_kvar"] == pytest.approx(result.dgs["DG2"]["q_kvar"], rel=1e-12)
    assert result.buses["DG4.c"]["v_pu"] == pytest.approx(result.buses["DG5.c"]["v_pu"], rel=1e-12)
