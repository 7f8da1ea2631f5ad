"""`mgflow solve FEEDER.dss`: what it prints and writes, against OpenDSS's solution of the
same script (dss-python) and the symmetrical components computed here from its voltages."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import ROOT
from unbalanced_opendss import opendss_solve

from mgflow.cli import main

IEEE13 = ROOT / "cases" / "opendss" / "13Bus" / "IEEE13Nodeckt.dss"
A = np.exp(2j * np.pi / 3)


@pytest.fixture(scope="module")
def ieee13(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, object]:
    run = CliRunner().invoke(main, ["solve", str(IEEE13), "--json"])
    assert run.exit_code == 0, run.output
    return json.loads(run.stdout), opendss_solve(IEEE13, tmp_path_factory.mktemp("dss"))


def test_every_node_is_opendss_s_voltage(ieee13: tuple[dict, object]) -> None:
    result, truth = ieee13
    assert {n["id"] for n in result["nodes"]} == set(truth.voltages_v)
    for node in result["nodes"]:
        v = truth.voltages_v[node["id"]]
        assert node["v_kv"] == pytest.approx(abs(v) / 1e3, abs=1e-6 * truth.base_v[node["id"]] / 1e3)
        assert node["v_pu"] == pytest.approx(abs(v) / truth.base_v[node["id"]], abs=1e-6)
        assert node["phase"] == "abcn"[int(node["id"].rsplit(".", 1)[1]) - 1]


def test_the_buses_sequence_voltages_and_unbalance_are_fortescue_s(ieee13: tuple[dict, object]) -> None:
    """V1 = (Va + a Vb + a^2 Vc) / 3, V2 = (Va + a^2 Vb + a Vc) / 3 from OpenDSS's voltages."""
    result, truth = ieee13
    checked = 0
    for bus in result["buses"]:
        phases = [truth.voltages_v.get(f"{bus['id']}.{k}") for k in (1, 2, 3)]
        if None in phases:
            assert bus["vuf_pct"] is None and bus["v_pu"] is None
            continue
        va, vb, vc = phases
        v1, v2 = (va + A * vb + A * A * vc) / 3, (va + A * A * vb + A * vc) / 3
        base = truth.base_v[f"{bus['id']}.1"]
        assert bus["v_pu"] == pytest.approx(abs(v1) / base, abs=1e-6)
        assert bus["vuf_pct"] == pytest.approx(100 * abs(v2) / abs(v1), abs=1e-4)
        checked += 1
    assert checked >= 9


def test_the_regulators_settle_on_opendss_s_taps(ieee13: tuple[dict, object]) -> None:
    result, truth = ieee13
    taps = {r["transformer"].lower(): r["tap_pu"] for r in result["regulators"]}
    assert set(taps) == {"reg1", "reg2", "reg3"}
    for name, tap in taps.items():
        assert tap == pytest.approx(truth.taps[name][-1], abs=1e-12)


def test_out_writes_the_tables_and_a_low_limit_warns(tmp_path: Path) -> None:
    run = CliRunner().invoke(main, ["solve", str(IEEE13), "--out", str(tmp_path / "r"), "--vuf-limit", "1"])
    assert run.exit_code == 0, run.output
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == [
        "buses.csv", "currents.csv", "injections.csv", "losses.csv", "mgflow-manifest.json", "nodes.csv",
        "profile.csv", "regulators.csv", "result.json",
    ]  # fmt: skip
    with (tmp_path / "r" / "buses.csv").open() as handle:
        over = sorted(row["id"] for row in csv.DictReader(handle) if row["vuf_pct"] and float(row["vuf_pct"]) > 1)
    assert over and f"above 1 % (EN 50160) at {len(over)} bus(es): " in run.output
    assert all(bus in run.output for bus in over)


@pytest.mark.parametrize("option", [["--enforce-q-lims"], ["--init", "flat"], ["--tol", "1e-6"], ["--f-hz", "50"]])
def test_an_option_of_the_balanced_power_flow_is_refused_for_a_script(option: list[str]) -> None:
    run = CliRunner().invoke(main, ["solve", str(IEEE13), *option])
    assert run.exit_code == 2
    assert option[0] in run.output and "not OpenDSS scripts" in run.output


def test_a_bad_script_names_its_file_and_line(tmp_path: Path) -> None:
    script = tmp_path / "bad.dss"
    script.write_text("New Circuit.c basekv=12.47\nNew Load.x bus1=a kw=ten\n")
    run = CliRunner().invoke(main, ["solve", str(script)])
    assert run.exit_code == 2
    assert f"{script}:2" in run.output


def test_a_bus_no_element_joins_to_the_source_is_named(tmp_path: Path) -> None:
    """A load on a bus nothing connects: its node's admittance is singular (Newton met NaN)."""
    script = tmp_path / "isolated.dss"
    script.write_text("New Circuit.c basekv=12.47\nNew Load.x bus1=island kw=10 kv=12.47\nSolve\n")
    run = CliRunner().invoke(main, ["solve", str(script)])
    assert run.exit_code == 2, run.output
    assert "bus(es) island (nodes island.1, island.2, island.3; on them: Load.x" in run.output
    assert f"{script}:2" in run.output and "Traceback" not in run.output
