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


MIXED = """function mpc = mixed
mpc.version = '2';
mpc.baseMVA = 10;
mpc.bus = [
	1	3	0	0	0	0	1	1.0	0	20	1	1.1	0.9;
	2	2	1.0	0.4	0	0.5	1	1.0	0	20	1	1.1	0.9;
	3	1	2.0	0.8	0.1	0	1	1.0	0	0.4	1	1.1	0.9;
	4	4	0	0	0	0	1	1.0	0	20	1	1.1	0.9;
];
mpc.gen = [
	1	0	0	10	-10	1.01	10	1	10	0;
	2	1.0	0	2	-2	1.02	10	1	5	0;
	2	0.5	0	1	-1	1.03	10	1	5	0;
	3	0.3	0.1	0	0	1.0	10	1	1	0;
	3	9.9	9.9	0	0	1.0	10	0	1	0;
];
mpc.branch = [
	1	2	0.01	0.05	0.02	15	0	0	0	0	1	-360	360;
	2	3	0.02	0.08	0	5	0	0	0.98	2.5	1	-360	360;
	1	3	0.05	0.20	0	0	0	0	0	0	0	-360	360;
];
"""


def test_matpower_details_taps_shifts_shunts_several_gens_isolated_buses(tmp_path):
    case = mgflow.load_case(_write(tmp_path, MIXED))
    assert set(case.notes) == {
        "1 isolated (type 4) buses left out",
        "1 out-of-service generators left out",
        "1 out-of-service branches left out",
    }
    kinds = {s["id"]: s["kind"] for s in case.sources}
    assert kinds == {"G1": "slack", "G2": "pv", "G3": "pv", "G4": "pq"}
    # MATPOWER's runpf holds a pv bus at its last generator's set-point: V0(gbus) = gen(on, VG)
    assert {s["v_pu"] for s in case.sources if s["bus"] == "2"} == {1.03}
    bus3 = next(b for b in case.buses if b["id"] == "3")
    assert bus3["v_base_kv"] == 0.4 and bus3["gs_kw"] == 100.0
    line = next(row for row in case.lines if row["id"] == "BR2")
    assert line["tap_ratio"] == 0.98 and line["shift_deg"] == 2.5
    result = mgflow.solve(case, tol=1e-11)
    assert result.buses["2"]["v_pu"] == pytest.approx(1.03, abs=1e-12)
    # the two pv generators of bus 2 share its reactive power equally, and P is as given
    g2, g3 = (next(s for s in result.sources if s["id"] == g) for g in ("G2", "G3"))
    assert g2["q_kvar"] == pytest.approx(g3["q_kvar"]) and g2["p_kw"] == 1000.0
    totals = result.totals
    assert abs(totals["generation_kw"] - totals["load_kw"] - totals["loss_kw"] - totals["shunt_kw"]) < 1e-6
