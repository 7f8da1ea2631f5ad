"""The command line: summary, JSON contract, output files, exit codes."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest
from click.testing import CliRunner
from conftest import CASES

import mgflow
from mgflow.cli import main


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_summary_names_iterations_frequency_buses_units_and_secondary():
    result = invoke("solve", CASES / "hierarchical_12bus.yaml")
    assert result.exit_code == 0, result.output
    text = result.output
    assert "converged in" in text and "frequency  50.000000 Hz" in text
    for word in ("B12", "DG5.c", "DG3", "loading %", "u_w", "losses"):
        assert word in text


def test_json_has_the_documented_keys_and_agrees_with_the_api():
    result = invoke("solve", CASES / "lab_3dg.yaml", "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    for key in (
        "converged",
        "iterations",
        "mismatch_history",
        "frequency_hz",
        "buses",
        "dgs",
        "lines",
        "secondary",
        "timings_s",
    ):
        assert key in data
    assert data["converged"] is True
    assert {"id", "v_pu", "angle_deg"} <= set(data["buses"][0])
    assert {"DG1.c", "DG2.c", "DG3.c"} <= {b["id"] for b in data["buses"]}
    assert {"id", "p_kw", "q_kvar"} <= set(data["dgs"][0])
    assert {"id", "p_from_kw", "q_from_kvar", "p_to_kw", "q_to_kvar", "loss_kw"} <= set(data["lines"][0])
    assert {"load", "build", "solve"} <= set(data["timings_s"])
    api = mgflow.solve(mgflow.load_case(CASES / "lab_3dg.yaml"))
    assert data["frequency_hz"] == api.frequency_hz
    assert data["iterations"] == len(data["mismatch_history"]) - 1 == api.iterations


def test_json_secondary_outputs():
    data = json.loads(invoke("solve", CASES / "hierarchical_12bus.yaml", "--json").output)
    assert set(data["secondary"]["u_v"]) == {"B3", "B6", "B9"}
    assert isinstance(data["secondary"]["u_w"], float)


def test_out_writes_json_and_csv_tables(tmp_path):
    result = invoke("solve", CASES / "hierarchical_12bus.yaml", "--out", tmp_path / "res")
    assert result.exit_code == 0, result.output
    written = {p.name for p in (tmp_path / "res").iterdir()}
    assert {"result.json", "buses.csv", "dgs.csv", "lines.csv", "loads.csv", "sources.csv", "feeders.csv"} <= written
    with (tmp_path / "res" / "buses.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    saved = json.loads((tmp_path / "res" / "result.json").read_text())
    assert [r["id"] for r in rows] == [b["id"] for b in saved["buses"]]
    assert float(rows[0]["v_pu"]) == saved["buses"][0]["v_pu"]


def test_non_convergence_exits_1_and_names_the_worst_equation():
    result = invoke("solve", CASES / "hierarchical_12bus.yaml", "--max-iter", "1")
    assert result.exit_code == 1
    assert "did not converge" in result.output and "worst equation" in result.output
    assert "balance at" in result.output or "restoration at" in result.output


def test_non_convergence_in_json_mode_reports_converged_false():
    result = invoke("solve", CASES / "lab_3dg.yaml", "--max-iter", "1", "--json")
    assert result.exit_code == 1
    data = json.loads(result.output.split("\nnot converged")[0])
    assert data["converged"] is False and data["status"] == "not_converged" and data["worst_equation"]


def test_an_infeasible_load_does_not_converge_and_is_not_returned(tmp_path):
    case = mgflow.load_case(CASES / "grid_feeder.yaml")
    heavy = case.with_values([("LD5", "p_kw", 5000.0)])
    with pytest.raises(mgflow.ConvergenceError) as info:
        mgflow.solve(heavy)
    assert info.value.worst_equation and info.value.mismatch_history


def test_usage_errors_exit_2():
    assert invoke("solve", CASES / "lab_3dg.yaml", "--tol", "-1").exit_code == 2
    assert invoke("solve").exit_code == 2


def test_matpower_case_from_the_command_line():
    result = invoke("solve", CASES / "case14.m", "--json")
    assert result.exit_code == 0
    assert len(json.loads(result.output)["buses"]) == 14


def test_to_frames_gives_dataframes():
    frames = mgflow.solve(mgflow.load_case(CASES / "droop_12bus.yaml")).to_frames()
    assert frames["buses"].loc["B12", "v_pu"] > 0.9
    assert list(frames["dgs"].index) == ["DG1", "DG2", "DG3", "DG4", "DG5"]


def test_format_reference_is_printed():
    assert "## `dgs` (CSV)" in invoke("format").output


def test_solve_path_does_not_import_heavy_packages():
    code = (
        "import sys, mgflow.cli; from click.testing import CliRunner; "
        f"CliRunner().invoke(mgflow.cli.main, ['solve', r'{CASES / 'lab_3dg.yaml'}']); "
        "print(sorted(m for m in ('pandas', 'casadi', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_with_values_sets_nested_keys_and_revalidates():
    case = mgflow.load_case(CASES / "lab_3dg.yaml")
    changed = case.with_values([("DG1", "feeder.r_ohm", 0.3), ("V2", "p_kw", 2.0)])
    assert changed.dgs[0]["feeder"]["r_ohm"] == 0.3 and changed.loads[1]["p_kw"] == 2.0
    assert case.dgs[0]["feeder"]["r_ohm"] == 0.1  # the original is untouched
    bare = mgflow.load_case(CASES / "hierarchical_12bus.yaml").with_values([("AC10", "q_min_kvar", -5.0)])
    assert bare.sources[0]["q_min_kvar"] == -5.0
    with pytest.raises(mgflow.CaseError, match="must be > 0"):
        case.with_values([("DG2", "kp", -1.0)])
    with pytest.raises(mgflow.CaseError, match="no element"):
        case.with_values([("NOPE", "p_kw", 1.0)])


def test_every_kind_of_error_has_its_exit_code_in_the_one_table():
    from mgflow import errors
    from mgflow.cli import ERROR_TABLE

    kinds = [k for k in vars(errors).values() if isinstance(k, type) and issubclass(k, errors.MgflowError)]
    public = [k for k in kinds if not k.__name__.startswith("_") and k is not errors.MgflowError]
    listed = {kind for kind, _, _ in ERROR_TABLE}
    assert set(public) <= listed
    codes = {kind.__name__: code for kind, code, _ in ERROR_TABLE}
    assert codes["CaseError"] == 2 and codes["EnvironmentFaultError"] == 6 and codes["UnstableError"] == 5
