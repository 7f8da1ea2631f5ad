"""The extended optimal power flow, each result against an independent truth."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re

import pytest
import yaml
from click.testing import CliRunner
from conftest import CASES, make_case

import mgflow
from mgflow import devices
from mgflow.cli import main
from mgflow.errors import CaseError
from mgflow.opf.model import build
from mgflow.opf.optimize import optimize
from mgflow.opf.reference import optimize_slsqp
from mgflow.studies.profile import read_profile

pytest.importorskip("casadi")

LAB = CASES / "lab_3dg.yaml"
LAB_DAY = CASES / "profiles" / "lab_day.csv"


def lab_opf(*args):
    """``mgflow opf`` on the lab microgrid with these further arguments."""
    return CliRunner().invoke(main, ["opf", str(LAB), *(str(a) for a in args)])


TABLE_3_3 = {
    "eta1": (7.317, -0.081, 5.85, 0.77),
    "eta2": (5.072, -0.037, 4.4, 0.18),
    "eta3": (8.249, -0.113, 5.45, 2.15),
}


@pytest.mark.parametrize("curve", list(TABLE_3_3))
@pytest.mark.parametrize("p_in_kw", [0.25, 1.0, 2.0])
def test_efficiency_curves_of_table_3_3(curve, p_in_kw):
    a1, a0, b1, b0 = TABLE_3_3[curve]
    eta = (a1 * p_in_kw + a0) / (p_in_kw**2 + b1 * p_in_kw + b0)  # eq. 3.3 by hand
    assert devices.efficiency(p_in_kw, a1, a0, b1, b0) == pytest.approx(eta, rel=1e-15)
    # eq. 3.4 recovers the same efficiency from the output power alone
    assert devices.efficiency_from_output(eta * p_in_kw, a1, a0, b1, b0) == pytest.approx(eta, rel=1e-12)


def test_table_3_3_value_at_one_kilowatt():
    # eta_1(1 kW) = (7.317 - 0.081) / (1 + 5.85 + 0.77)
    assert devices.efficiency(1.0, *TABLE_3_3["eta1"]) == pytest.approx(7.236 / 7.62, rel=1e-12)


def _symmetric_case(**dg_overrides):
    unit = {
        "control": "droop",
        "kp": 1.25e-5,
        "kq": 1e-3,
        "s_max_kva": 2.5,
        "feeder": {"r_ohm": 0.1, "l_mh": 1.25},
        "efficiency": {"a1": 7.317, "a0": -0.081, "b1": 5.85, "b0": 0.77},
    }
    return make_case(
        buses=[{"id": "A"}, {"id": "M"}, {"id": "B"}],
        lines=[
            {"id": "L1", "from": "A", "to": "M", "r_ohm": 0.45, "l_mh": 1.45},
            {"id": "L2", "from": "M", "to": "B", "r_ohm": 0.45, "l_mh": 1.45},
        ],
        loads=[{"id": "LM", "bus": "M", "p_kw": 2.5, "q_kvar": 1.0}],
        dgs=[{"id": "G1", "bus": "A", **unit}, {"id": "G2", "bus": "B", **unit, **dg_overrides}],
        opf={"weights": {"efficiency": 1.0, "voltage": 10.0}, "pcc": ["A", "M", "B"]},
    )


def test_two_identical_units_share_equally():
    result = optimize(_symmetric_case())
    assert result.optimal, result.message
    g1, g2 = result.dgs["G1"], result.dgs["G2"]
    assert g1["p_kw"] == pytest.approx(g2["p_kw"], abs=1e-6)
    assert g1["q_kvar"] == pytest.approx(g2["q_kvar"], abs=1e-6)


def test_a_binding_capacity_holds_its_unit_at_s_max():
    case = mgflow.load_case(CASES / "lab_3dg.yaml").with_values([("DG3", "s_max_kva", 1.0)])
    free = optimize(mgflow.load_case(CASES / "lab_3dg.yaml"))
    assert free.dgs["DG3"]["s_kva"] > 1.2  # unconstrained, DG3 would take more
    result = optimize(case)
    assert result.optimal, result.message
    assert result.dgs["DG3"]["s_kva"] == pytest.approx(1.0, abs=1e-6)
    # and the Newton power flow with the chosen settings agrees
    pf = mgflow.solve(case.with_values(result.settings()))
    assert pf.dgs["DG3"]["s_kva"] <= 1.0 + 1e-6


def test_every_optimum_is_rechecked_by_the_newton_power_flow():
    result = optimize(mgflow.load_case(CASES / "lab_3dg.yaml"))
    assert result.check["passed"], result.check
    assert result.check["max_error"]["v_pu"] < 1e-6


def test_independent_slsqp_over_the_newton_power_flow_finds_the_same_optimum():
    case = mgflow.load_case(CASES / "lab_3dg.yaml")
    eopf = optimize(case)
    reference = optimize_slsqp(case)
    assert eopf.optimal and reference.success, reference.message
    assert reference.objective == pytest.approx(eopf.objective, rel=1e-5)


def test_capacity_below_the_load_is_infeasible_with_a_clear_message(tmp_path):
    case = mgflow.load_case(CASES / "lab_3dg.yaml").with_values([(f"DG{k}", "s_max_kva", 0.8) for k in (1, 2, 3)])
    result = optimize(case)
    assert result.status == "infeasible"
    assert "capacity" in result.message and "below the load" in result.message
    path = tmp_path / "small.yaml"
    data = case.to_dict()
    import yaml

    path.write_text(yaml.safe_dump(data))
    cli = CliRunner().invoke(main, ["opf", str(path)])
    assert cli.exit_code == 3, cli.output
    assert "below the load" in cli.output and "Traceback" not in cli.output


def test_hierarchical_units_are_refused_with_the_unit_named():
    with pytest.raises(CaseError, match="hierarchical") as info:
        build(mgflow.load_case(CASES / "hierarchical_12bus.yaml"))
    assert info.value.row == "DG1"


def _profile(tmp_path, text):
    path = tmp_path / "p.csv"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("hour,V9.p_kw\n0,1\n", ["V9.p_kw", "no element"]),
        ("hour,V2.p_kv\n0,1\n", ["V2.p_kv", "not a numeric key"]),
        ("hour,V2.p_kw\n0,1\n1,nan\n", ["profile[1].V2.p_kw", "finite"]),
        ("hour,V2.p_kw\n0,1\n1,-2\n", ["profile[1].V2.p_kw", "negative"]),
        ("hour,V2.p_kw\n0,abc\n", ["profile[0].V2.p_kw", "expected a number"]),
        ("hour,DG1.s_max_kva\n0,-1\n", ["profile[0].DG1.s_max_kva", "> 0"]),
    ],
)
def test_bad_profiles_name_the_row_and_column(tmp_path, text, fragments):
    case = mgflow.load_case(CASES / "lab_3dg.yaml")
    with pytest.raises(CaseError) as info:
        read_profile(_profile(tmp_path, text), case)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, message
    cli = lab_opf("--profile", _profile(tmp_path, text))
    assert cli.exit_code == 2 and "Traceback" not in cli.output


def test_lab_day_profile_runs_every_step_with_its_baseline(tmp_path):
    result = lab_opf("--profile", LAB_DAY, "--out", tmp_path, "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    summary = data["summary"]
    assert summary["steps"] == summary["optimal"] == 24
    # The EOPF minimises the very losses the baseline is measured by.
    for row in data["steps"]:
        assert row["f_eta"] <= row["baseline.f_eta"] + 1e-9
    assert summary["eopf"]["system_efficiency"] > summary["baseline"]["system_efficiency"]
    assert (tmp_path / "profile.csv").exists() and (tmp_path / "summary.json").exists()


def test_a_failing_step_is_recorded_and_the_run_goes_on(tmp_path):
    text = "hour,DG1.s_max_kva,DG2.s_max_kva,DG3.s_max_kva\n0,2.5,2.5,2.5\n1,0.5,0.5,0.5\n2,2.5,2.5,2.5\n"
    result = lab_opf("--profile", _profile(tmp_path, text))
    assert result.exit_code == 3
    assert "step 1: infeasible" in result.output
    assert "2 of 3 steps optimal" in result.output


def test_check_command_passes_a_true_result_and_fails_a_tampered_one(tmp_path):
    out = lab_opf("--json")
    assert out.exit_code == 0
    data = json.loads(out.stdout)
    good = tmp_path / "good.json"
    good.write_text(json.dumps(data))
    ok = CliRunner().invoke(main, ["check", str(good), str(CASES / "lab_3dg.yaml")])
    assert ok.exit_code == 0, ok.output
    data["buses"][1]["v_pu"] += 1e-4
    data["objective"] *= 1.01
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    failed = CliRunner().invoke(main, ["check", str(bad), str(CASES / "lab_3dg.yaml"), "--json"])
    assert failed.exit_code == 1
    report = json.loads(failed.stdout)
    assert not report["passed"] and len(report["problems"]) == 2
    text = CliRunner().invoke(main, ["check", str(bad), str(CASES / "lab_3dg.yaml")])
    assert "FAILED" in text.output and "angle deg" in text.output


@pytest.mark.parametrize(
    ("tamper", "words"),
    [
        (lambda d: d.pop("dgs"), "missing dgs"),
        (lambda d: d["dgs"].pop(0), "no row for the case's units DG1"),
        (lambda d: d["dgs"][0].update(kp="x"), r"dgs\[DG1\]\.kp: expected a finite number"),
        (lambda d: d["dgs"][0].pop("kq"), r"dgs\[DG1\]\.kq: missing"),
        (lambda d: d["buses"].append({"id": "B99", "v_pu": 1, "angle_deg": 0}), "a result of another case"),
        (lambda d: d.update(objective=None), "objective: expected a finite number"),
        (lambda d: d["buses"].__setitem__(0, 5), r"buses\[#1\]\.id"),
    ],
)
def test_check_blames_a_bad_result_file_on_itself(tmp_path, tamper, words):
    data = json.loads(lab_opf("--json").stdout)
    tamper(data)
    path = tmp_path / "r.json"
    path.write_text(json.dumps(data))
    result = CliRunner().invoke(main, ["check", str(path), str(CASES / "lab_3dg.yaml")])
    assert result.exit_code == 2, result.output
    assert re.search(words, result.output) and "r.json" in result.output


def test_opf_json_has_the_documented_keys():
    data = json.loads(lab_opf("--json").stdout)
    for key in ("status", "objective", "f_eta", "f_v", "frequency_hz", "dgs", "buses", "solver"):
        assert key in data
    assert {"id", "kp", "kq", "v_set_pu", "p_kw", "q_kvar", "s_kva", "efficiency"} <= set(data["dgs"][0])
    assert {"iterations", "time_s"} <= set(data["solver"])
    assert math.isclose(data["objective"], data["f_eta"] + 100.0 * data["f_v"], rel_tol=1e-12)


def test_plots_are_written(tmp_path):
    result = lab_opf("--profile", LAB_DAY, "--plot", tmp_path)
    assert result.exit_code == 0
    names = {p.name for p in tmp_path.iterdir()}
    pngs = {"units_p_kw.png", "units_q_kvar.png", "units_efficiency.png", "pcc_voltages.png"}
    assert pngs | {"inputs_kW.png", "inputs_kVA.png", "mgflow-manifest.json"} <= names
    assert all((tmp_path / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for n in names if n.endswith(".png"))


def test_frequency_band_and_bus_voltage_limits_bind():
    case = mgflow.load_case(CASES / "lab_3dg.yaml")
    free = optimize(case)
    # f >= 49.9997 Hz is reachable (kp >= 1e-6 allows 4.2 kW at 2.2e-4 Hz below f*)
    second = case.buses[1]["id"]
    assert free.frequency_hz < 49.9997 and free.buses[second]["v_pu"] < 0.9998
    data = case.to_dict()
    data["opf"]["f_hz"] = [49.9997, 50.2]
    data["buses"][1]["vmin_pu"] = 0.9998
    bound = optimize(mgflow.Case.from_dict(data))
    assert bound.optimal, bound.message
    assert bound.frequency_hz == pytest.approx(49.9997, abs=1e-8)
    assert bound.buses[second]["v_pu"] == pytest.approx(0.9998, abs=1e-8)
    assert bound.objective > free.objective


def test_write_case_holds_the_optimum_and_its_stability_flag_matches_mgflow_modes(tmp_path):
    """The written case, read and linearised anew by ``mgflow modes``, has the settings the
    EOPF chose and the rightmost mode the EOPF's stability check reported."""
    written = tmp_path / "best.yaml"
    result = lab_opf("--json", "--write-case", written)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    best = mgflow.load_case(written)
    for unit in data["dgs"]:
        row = next(dg for dg in best.dgs if dg["id"] == unit["id"])
        assert (row["kp"], row["kq"], row["v_set_pu"]) == (unit["kp"], unit["kq"], unit["v_set_pu"])
    modes = CliRunner().invoke(main, ["modes", str(written), "--json"])
    reported = json.loads(modes.stdout)
    assert data["stability"]["checked"] and data["stability"]["stable"] == reported["stable"]
    assert data["stability"]["max_real_part"] == pytest.approx(reported["max_real_part"], rel=1e-6)
    skipped = lab_opf("--json", "--no-stability-check")
    assert json.loads(skipped.stdout)["stability"] is None


def test_write_cases_writes_one_case_per_optimal_step(tmp_path):
    result = lab_opf("--profile", LAB_DAY, "--write-cases", tmp_path)
    assert result.exit_code == 0, result.output
    written = sorted(p.name for p in tmp_path.glob("*.yaml"))
    assert len(written) == 24 and "01_00.yaml" in written
    mgflow.load_case(tmp_path / "01_00.yaml")


def test_decisions_on_their_bounds_and_a_voltage_only_objective_are_said(tmp_path):
    data = mgflow.load_case(LAB).to_dict()
    for dg in data["dgs"]:
        dg.pop("efficiency")
    path = tmp_path / "no_eta.yaml"
    path.write_text(yaml.safe_dump(data))
    result = CliRunner().invoke(main, ["opf", str(path), "--json"])
    warnings = json.loads(result.stdout)["warnings"]
    assert any("the objective is the PCC voltage term alone" in w for w in warnings)
    on_bounds = json.loads(lab_opf("--json").stdout)["warnings"]
    # the plain lab optimum puts kp at its lower bound (closing note of the stability margin)
    assert any("kp at its lower bound" in w for w in on_bounds)


def test_a_margin_the_case_itself_meets_never_ends_infeasible(monkeypatch):
    """When the cutting planes fail, the result is a point that meets the margin and is at
    least as good as the case's own settings (both measured without the NLP: the Newton
    power flow's objective and the modes of the written settings)."""
    from mgflow.opf import stability
    from mgflow.opf.optimize import objective_terms, optimize

    def failing(case, model, problem, first, margin, resolve):
        return dataclasses.replace(first, status="infeasible", message="the cut excluded every point")

    monkeypatch.setattr(stability, "_cutting_planes", failing)
    case = mgflow.load_case(LAB)
    data = case.to_dict()
    data["opf"]["min_damping_per_s"] = 1.0
    with_margin = mgflow.Case.from_dict(data, case.source)
    own_sigma = stability.stability_at(with_margin, [])["max_real_part"]
    assert own_sigma <= -1.0  # the case's own settings meet the margin
    result = optimize(with_margin)
    assert result.optimal and result.stability["fallback"]
    weights = data["opf"]["weights"]
    f_eta, f_v, _, _ = objective_terms(with_margin, mgflow.solve(with_margin))
    own_objective = weights["efficiency"] * f_eta + weights["voltage"] * f_v
    assert result.objective <= own_objective + 1e-9
    assert stability.stability_at(with_margin, result.settings())["max_real_part"] <= -1.0 + 1e-9


def test_a_profile_streams_its_rows_and_a_killed_run_resumes(tmp_path):
    full = tmp_path / "full"
    assert lab_opf("--profile", LAB_DAY, "--out", full).exit_code == 0
    whole = list(csv.DictReader((full / "profile.csv").read_text().splitlines()))
    assert len(whole) == 24
    cut = tmp_path / "cut"
    cut.mkdir()
    lines = (full / "profile.csv").read_text().splitlines(keepends=True)
    (cut / "profile.csv").write_text("".join(lines[:11]) + lines[11][:40])  # killed in row 11
    (cut / "mgflow-manifest.json").write_text((full / "mgflow-manifest.json").read_text())
    refused = lab_opf("--profile", LAB_DAY, "--out", cut)
    assert refused.exit_code == 2 and "--resume" in refused.output
    resumed = lab_opf("--profile", LAB_DAY, "--out", cut, "--resume")
    assert resumed.exit_code == 0, resumed.output
    again = list(csv.DictReader((cut / "profile.csv").read_text().splitlines()))
    assert [r["step"] for r in again] == [r["step"] for r in whole]
    for a, b in zip(again, whole, strict=True):
        assert a["status"] == b["status"] == "optimal"
        assert float(a["objective"]) == pytest.approx(float(b["objective"]), rel=1e-6)
    summary = json.loads((cut / "summary.json").read_text())
    assert summary["steps"] == summary["optimal"] == 24
