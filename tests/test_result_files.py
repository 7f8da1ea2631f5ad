"""Results know their files: what a command writes into --out is its result's ``files()``,
name for name, and each CSV holds the result's own table; the periodic steady state and the
method comparison keep the result contract."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import CASES
from test_results import _check_contract

import mgflow
from mgflow.case.steps import Step
from mgflow.cli import main
from mgflow.opf.optimize import objective_terms
from mgflow.opf.run import run_profile
from mgflow.periodic.compare import compare_methods
from mgflow.periodic.run import pss
from mgflow.report.output import MANIFEST
from mgflow.scan.run import scan
from mgflow.studies.sweep_study import run_sweep_study

HIER = CASES / "hierarchical_12bus.yaml"
TIMEY = ("time", "timings", "wall", "build_s")


def _run(*args: object, exit_code: int = 0) -> None:
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exit_code == exit_code, result.output


def _rendered(content) -> str:
    if isinstance(content, str):
        return content
    handle = io.StringIO(newline="")
    content(handle)
    return handle.getvalue()


def _timeless(value):
    """A JSON value without the keys that name a time (they differ run to run)."""
    if isinstance(value, dict):
        return {k: _timeless(v) for k, v in value.items() if not any(word in k for word in TIMEY)}
    if isinstance(value, list):
        return [_timeless(v) for v in value]
    return value


def _same_files(out: Path, files) -> None:
    """``out`` holds exactly ``files`` (and the manifest), each as rendered; JSON up to its times."""
    assert sorted(p.name for p in out.iterdir()) == sorted([*files, MANIFEST])
    for name, content in files.items():
        written = (out / name).read_bytes()  # bytes: the CSVs' line endings are part of the contract
        if name.endswith(".json"):
            assert _timeless(json.loads(written)) == _timeless(json.loads(_rendered(content))), name
        else:
            assert written == _rendered(content).encode(), name


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_solve_writes_the_power_flow_result_files_and_its_tables(tmp_path: Path):
    _run("solve", HIER, "--out", tmp_path)
    result = mgflow.solve(mgflow.load_case(HIER))
    _same_files(tmp_path, result.files())
    for name, table in result.tables().items():
        if not table:
            assert not (tmp_path / f"{name}.csv").exists()
            continue
        rows = _csv_rows(tmp_path / f"{name}.csv")
        assert [row["id"] for row in rows] == table.ids
        for row, expected in zip(rows, table, strict=True):
            for key, value in expected.items():
                got = row[key]
                if isinstance(value, float):
                    assert float(got) == value, (name, key)  # repr round-trips a float exactly
                else:
                    assert got == ("" if value is None else str(value)), (name, key)


def test_opf_writes_the_optimum_with_its_baseline(tmp_path: Path):
    lab = CASES / "lab_3dg.yaml"
    _run("opf", lab, "--out", tmp_path)
    run = run_profile(mgflow.load_case(lab), [Step("case", ())])
    result = run.single()
    _same_files(tmp_path, result.files())
    written = json.loads((tmp_path / "result.json").read_text(encoding="utf-8"))
    # the baseline is the case's own droop settings solved by the power flow, as the row has it
    assert written["baseline"]["status"] == "converged"
    case = mgflow.load_case(lab)
    f_eta, f_v, _, _ = objective_terms(case, mgflow.solve(case))
    assert written["baseline"]["f_eta"] == f_eta == result.baseline["f_eta"]
    assert written["baseline"]["f_v"] == f_v
    assert [row["id"] for row in _csv_rows(tmp_path / "dgs.csv")] == result.dgs.ids


def test_sweep_writes_the_study_files(tmp_path: Path):
    _run("sweep", HIER, "--all-loads", "--lambda", "0:0.5:0.25", "--compare", "droop", "--to-limit", "--out", tmp_path)
    study = run_sweep_study(mgflow.load_case(HIER), [0.0, 0.25, 0.5], None, compare=True, to_limit=True)
    _same_files(tmp_path, study.files())
    assert {"sweep.csv", "sweep_droop.csv", "compare.csv", "pv.csv", "summary.json"} == set(study.files())
    points = _csv_rows(tmp_path / "sweep.csv")
    assert [float(row["lambda"]) for row in points] == study.tables()["points"].ids


def test_scan_writes_the_scan_files(tmp_path: Path):
    case_path = CASES / "resonance_3dg.yaml"
    _run("scan", case_path, "--harmonics", "--points", "200", "--out", tmp_path)
    result = scan(mgflow.load_case(case_path), points=200, harmonics=True)
    _same_files(tmp_path, result.files())
    resonances = _csv_rows(tmp_path / "resonances.csv")
    assert [float(row["f_hz"]) for row in resonances] == [r["f_hz"] for r in result.tables()["resonances"]]


@pytest.fixture(scope="module")
def pss_3dg():
    case = mgflow.load_case(CASES / "pss_3dg.yaml")
    return case, pss(case)


def test_pss_writes_its_files_decimated_or_full(pss_3dg, tmp_path: Path):
    _, result = pss_3dg
    code = 5 if result.status == "unstable" else 0  # pss_3dg's orbit is unstable: still written
    _run("pss", CASES / "pss_3dg.yaml", "--out", tmp_path / "decimated", exit_code=code)
    _same_files(tmp_path / "decimated", result.files())
    _run("pss", CASES / "pss_3dg.yaml", "--waveforms", "full", "--out", tmp_path / "full", exit_code=code)
    _same_files(tmp_path / "full", result.files(full_waveforms=True))
    full = _csv_rows(tmp_path / "full" / "waveforms.csv")
    assert len(full) == len(result.waveforms["time_s"]) > len(_csv_rows(tmp_path / "decimated" / "waveforms.csv"))


def test_the_periodic_steady_state_and_the_comparison_keep_the_result_contract(pss_3dg):
    case, result = pss_3dg
    _check_contract(result, {"harmonics", "units"})
    assert result.status in ("stable", "marginal", "unstable", "not assessed")
    assert {"build", "solve", "floquet"} <= set(result.timings_s)
    comparison = compare_methods(case, methods=("newton-krylov", "nd"))
    _check_contract(comparison, {"methods"})
    assert comparison.tables()["methods"].ids == ["newton-krylov", "nd"]
    assert comparison.timings_s["total"] >= sum(run.time_s for run in comparison.runs)
    history = list(csv.DictReader(io.StringIO(_rendered(comparison.files()["methods.csv"]))))
    assert len(history) == sum(len(run.mismatch_history) for run in comparison.runs)
