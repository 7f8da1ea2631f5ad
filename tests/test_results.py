"""One result contract: every result is frozen, has a status and timings, tables keyed by
element id, and its JSON, dict and frames say the same thing."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.events import Event
from mgflow.dynamics.modes import operating_point_modes
from mgflow.dynamics.simulate import simulate
from mgflow.dynamics.validate import validate
from mgflow.opf.optimize import optimize
from mgflow.opf.run import run_profile
from mgflow.results import KeyedTable, to_json
from mgflow.studies.batch import run_batch
from mgflow.studies.profile import read_profile
from mgflow.studies.sweep_study import run_sweep_study

LAB = CASES / "lab_3dg.yaml"
HIER = CASES / "hierarchical_12bus.yaml"


@settings(deadline=None)  # the first example imports pandas
@given(
    st.lists(st.text(min_size=1, max_size=6), min_size=0, max_size=30, unique=True),
    st.integers(min_value=0, max_value=2**31),
)
def test_a_keyed_table_finds_every_row_by_its_id(ids, seed):
    values = np.random.default_rng(seed).normal(size=len(ids))
    table = KeyedTable({"id": np.array(ids, dtype=object), "x": values})
    assert len(table) == len(ids) and table.ids == ids
    for k, element in enumerate(ids):
        assert element in table
        assert table[element] == {"id": element, "x": float(values[k])}
    assert [row["id"] for row in table] == ids
    frame = table.to_frame()
    assert list(frame.index) == ids and np.array_equal(frame["x"].to_numpy(), values)
    assert KeyedTable.from_rows(table.records()).records() == table.records()
    with pytest.raises(KeyError, match="no 'not an id'"):
        table["not an id"]


def test_rows_with_different_keys_make_one_table_with_gaps():
    table = KeyedTable.from_rows([{"id": "a", "x": 1.0}, {"id": "b", "y": 2.0}])
    assert table["a"] == {"id": "a", "x": 1.0, "y": None}
    assert list(table.columns) == ["id", "x", "y"]
    with pytest.raises(ValueError, match="different lengths"):
        KeyedTable({"id": [1, 2], "x": [1.0]})


def _json_equal(result):
    """to_json is to_dict with NaN and infinity as null."""
    return json.loads(result.to_json()) == json.loads(to_json(result.to_dict()))


def _same_cell(a, b):
    """NaN is NaN; a cell holding an array (a spectrum) is compared element by element."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    return (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)) or a == b


def _check_contract(result, tables):
    assert isinstance(result.status, str) and result.status
    assert all(isinstance(v, float) and v >= 0.0 for v in result.timings_s.values())
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.timings_s = {}
    assert set(result.tables()) == set(tables)
    frames = result.to_frames()
    for name, table in result.tables().items():
        frame = frames[name]
        assert list(frame.index) == table.ids
        for column in frame.columns:
            expected = [row[column] for row in table]
            got = frame[column].tolist()
            assert all(_same_cell(a, b) for a, b in zip(got, expected, strict=True)), (name, column)
    assert _json_equal(result)
    return frames


def test_the_power_flow_result():
    result = mgflow.solve(mgflow.load_case(HIER))
    _check_contract(result, {"buses", "dgs", "sources", "loads", "lines", "feeders"})
    assert result.status == "converged" and result.converged
    assert result.mismatch_history[-1] <= result.tolerance
    data = result.to_dict()
    assert data["status"] == "converged" and data["converged"] is True
    assert set(result.timings_s) == {"build", "solve", "report"}
    assert result.buses["B4"] == next(row for row in data["buses"] if row["id"] == "B4")
    assert "convergence" in result.to_frames()


def test_the_opf_result():
    result = optimize(mgflow.load_case(LAB))
    _check_contract(result, {"dgs", "buses"})
    assert result.status == "optimal"
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.status = "failed"
    kp = {d["id"]: d["kp"] for d in result.to_dict()["dgs"]}
    assert {unit: result.dgs[unit]["kp"] for unit in kp} == kp
    assert result.timings_s["total"] >= result.timings_s["solve"]


def test_the_profile_sweep_and_batch_results(tmp_path: Path):
    case = mgflow.load_case(LAB)
    steps = read_profile(CASES / "profiles" / "lab_day.csv", case)[:3]
    run = run_profile(case, steps, stability_check=False)
    _check_contract(run, {"steps"})
    assert run.status == "completed" and run.tables()["steps"].ids == [s.label for s in steps]

    study = run_sweep_study(mgflow.load_case(HIER), [0.0, 0.5], None, compare=True)
    _check_contract(study, {"points", "droop_points", "compare"})
    assert study.status == "completed"
    assert study.tables()["points"][0.5]["converged"] is True

    summary = run_batch(case, steps, tmp_path / "batch.csv")
    _check_contract(summary, set())
    assert summary.status == "completed"
    frame = summary.to_frames()["scenarios"]
    assert list(frame.index) == [s.label for s in steps] and (frame["status"] == "converged").all()


def test_the_time_domain_results():
    case = mgflow.load_case(HIER)
    model = build_model(case)
    run = simulate(model, 0.2, events=[Event(0.1, "load", "L4", {"p_kw": 20.0})])
    _check_contract(run, {"units"})
    assert run.status == "completed" and run.to_dict()["t_end_s"] == pytest.approx(0.2)
    series = run.to_frames()["timeseries"]
    assert series["time_s"].iloc[-1] == pytest.approx(0.2) and len(series) == len(run.time_s)
    # the final powers are the last row of the time series
    assert run.units()["DG1"]["p_kw"] == pytest.approx(series["DG1.p_kw"].iloc[-1], abs=0.0)

    modes = operating_point_modes(model)
    _check_contract(modes, {"modes"})
    table = modes.table(3)
    assert table.ids == [1, 2, 3] and table[1]["real"] == pytest.approx(modes.max_real_part)
    assert modes.status == ("stable" if modes.max_real_part < 0 else "unstable")


def test_the_validation_result():
    result = validate(mgflow.load_case(LAB))
    _check_contract(result, {"buses", "dgs"})
    assert result.status == "passed" and result.wall_s == pytest.approx(sum(result.timings_s.values()))


def test_a_keyed_table_still_reads_as_the_list_of_rows_it_replaced():
    """Code written against the lists of rows (and the README's result.bus / result.dg)
    keeps working: positions, slices, equality with the list."""
    result = mgflow.solve(mgflow.load_case(HIER))
    rows = result.to_dict()["buses"]
    assert result.buses[0] == rows[0] and result.buses[-1] == rows[-1] and result.buses[1:3] == rows[1:3]
    assert result.buses == rows and result.bus("B4") == result.buses["B4"]
    assert list(result.columns["buses"]["v_pu"]) == [row["v_pu"] for row in rows]
    assert result.table("buses") is result.buses
    opt = optimize(mgflow.load_case(LAB), stability_check=False)
    assert opt.dg("DG2") == opt.dgs["DG2"] == opt.to_dict()["dgs"][1]
    modes = operating_point_modes(build_model(mgflow.load_case(HIER))).table(3)
    assert modes[1]["mode"] == 1  # an int that is an id is the id (ranks start at 1)
    from mgflow.dynamics.model import build_model as old_path

    assert old_path(mgflow.load_case(LAB)).state_names == build_model(mgflow.load_case(LAB)).state_names
