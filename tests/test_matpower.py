"""MATPOWER import: the IEEE 14-bus case against pandapower, and bad files."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CASES

import mgflow
from mgflow.errors import CaseError


def test_case14_voltages_equal_pandapowers():
    pp = pytest.importorskip("pandapower")
    pn = pytest.importorskip("pandapower.networks")
    net = pn.case14()  # pandapower's own copy of the IEEE 14-bus data, not our file
    pp.runpp(net, tolerance_mva=1e-11, calculate_voltage_angles=True, init="flat")
    result = mgflow.solve(mgflow.load_case(CASES / "case14.m"), tol=1e-11)
    ours = {b["id"]: b for b in result.buses}
    for index, row in net.res_bus.iterrows():
        bus = (
            ours[str(int(net.bus.at[index, "name"]))] if net.bus.at[index, "name"] is not None else ours[str(index + 1)]
        )
        assert abs(bus["v_pu"] - row.vm_pu) < 1e-6
        assert abs(np.radians(bus["angle_deg"] - row.va_degree)) < 1e-6


def test_case14_slack_generation_equals_pandapowers():
    pp = pytest.importorskip("pandapower")
    pn = pytest.importorskip("pandapower.networks")
    net = pn.case14()
    pp.runpp(net, tolerance_mva=1e-11)
    result = mgflow.solve(mgflow.load_case(CASES / "case14.m"), tol=1e-11)
    slack = next(s for s in result.sources if s["kind"] == "slack")
    assert slack["p_kw"] / 1e3 == pytest.approx(net.res_ext_grid.p_mw.iloc[0], abs=1e-6)


def _write(tmp_path, text):
    path = tmp_path / "bad.m"
    path.write_text(text)
    return path


def test_a_file_without_version_2_is_rejected(tmp_path):
    with pytest.raises(CaseError, match="version 2"):
        mgflow.load_case(_write(tmp_path, "mpc.baseMVA = 100;\n"))


def test_ragged_matrix_rows_are_named(tmp_path):
    text = (
        (CASES / "case14.m")
        .read_text()
        .replace("\t2\t2\t21.7\t12.7\t0\t0\t1\t1.045\t-4.98\t0\t1\t1.06\t0.94;", "\t2\t2\t21.7;")
    )
    with pytest.raises(CaseError) as info:
        mgflow.load_case(_write(tmp_path, text))
    assert info.value.table == "bus" and info.value.row == "2"


def test_out_of_service_branches_are_left_out_and_said(tmp_path):
    text = (CASES / "case14.m").read_text().replace("0.0528\t0\t0\t0\t0\t0\t1\t", "0.0528\t0\t0\t0\t0\t0\t0\t")
    case = mgflow.load_case(_write(tmp_path, text))
    assert len(case.lines) == 19
    assert case.notes == ("1 out-of-service branches left out",)
