"""What a new user of the Python API meets first: ``print(case)``, ``mgflow.solve`` of a
path, settings refused up front, ``with_values`` of a mapping, and the units of the
solve summary chosen from the case's base."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import CASES
from hypothesis import given
from hypothesis import strategies as st

import mgflow
from mgflow.case.matlab import evaluate
from mgflow.pf.solve import check_settings
from mgflow.report.text import summary

LAB = CASES / "lab_3dg.yaml"
CASE14 = CASES / "case14.m"


def test_print_of_a_matpower_case_counts_what_the_file_holds():
    """Truth: the rows of the file's own matrices, evaluated (a load per bus with PD or
    QD, a source per generator in service) and its baseMVA."""
    mpc = evaluate(CASE14.read_text(encoding="utf-8"), str(CASE14)).fields
    bus, gen, branch = mpc["bus"], mpc["gen"], mpc["branch"]
    loads = int(np.sum((bus[:, 2] != 0) | (bus[:, 3] != 0)))
    text = str(mgflow.load_case(CASE14))
    assert text == (
        f"case14 ({CASE14}): {len(bus)} buses, {len(branch)} lines, {loads} loads, 0 units, "
        f"{int(np.sum(gen[:, 7] > 0))} sources; base {float(mpc['baseMVA'][0, 0]):g} MVA, f* 50 Hz"
    )


def test_print_of_a_yaml_case_is_one_short_line():
    case = mgflow.load_case(LAB)
    assert str(case) == f"lab-3dg ({LAB}): 3 buses, 2 lines, 3 loads, 3 units; base 10 kVA, 0.4 kV, f* 50 Hz"
    assert repr(case) == f"<Case {case}>"


@pytest.mark.parametrize("kind", [str, Path])
def test_solve_takes_the_path_of_a_case(kind):
    for path in (LAB, CASE14):
        by_path = mgflow.solve(kind(path))
        by_case = mgflow.solve(mgflow.load_case(path))
        assert by_path.frequency_hz == by_case.frequency_hz
        assert list(by_path.buses.column("v_pu")) == list(by_case.buses.column("v_pu"))


def test_solve_of_something_else_says_what_it_takes():
    with pytest.raises(TypeError, match="a Case or the path of a case file"):
        mgflow.solve(42)  # type: ignore[arg-type]


BAD_TOL = st.floats(max_value=0.0) | st.sampled_from([math.nan, math.inf, -math.inf, True])
BAD_MAX_ITER = st.integers(max_value=0) | st.sampled_from([2.5, True, "30"])


@given(tol=BAD_TOL)
def test_a_tolerance_that_is_not_a_positive_finite_number_is_refused(tol):
    with pytest.raises(ValueError, match="tol must be a finite number > 0"):
        mgflow.solve(mgflow.load_case(LAB), tol=tol)


@given(max_iter=BAD_MAX_ITER)
def test_an_iteration_limit_below_one_is_refused(max_iter):
    with pytest.raises(ValueError, match="max_iter must be a whole number >= 1"):
        mgflow.solve(mgflow.load_case(LAB), max_iter=max_iter)


@given(tol=st.floats(min_value=1e-300, max_value=1e300), max_iter=st.integers(1, 10**6))
def test_every_positive_setting_is_taken(tol, max_iter):
    check_settings(tol, max_iter)


def test_with_values_takes_a_mapping_of_profile_column_names():
    case = mgflow.load_case(LAB)
    triples = [("DG1", "kp", 2e-5), ("V2", "p_kw", 1.7), ("DG2", "feeder.r_ohm", 0.2)]
    mapped = case.with_values({"DG1.kp": 2e-5, "V2.p_kw": 1.7, "DG2.feeder.r_ohm": 0.2})
    assert mapped.to_dict() == case.with_values(triples).to_dict()
    assert mapped.dgs[1]["feeder"]["r_ohm"] == 0.2 and mapped.dgs[0]["kp"] == 2e-5


@pytest.mark.parametrize("values", [{"DG1", "kp"}, "DG1.kp", 5, [("DG1", "kp")], {1: 2.0}, [("DG1", 3, 1.0)]])
def test_with_values_of_another_shape_says_what_it_takes(values):
    with pytest.raises(TypeError, match=r"triples.*or a mapping \{'<id>.<key>': value\}"):
        mgflow.load_case(LAB).with_values(values)


def test_with_values_of_an_unknown_element_names_it():
    with pytest.raises(mgflow.CaseError, match="no element with id 'DG9'"):
        mgflow.load_case(LAB).with_values({"DG9.kp": 1e-5})


def test_a_profile_column_of_a_nested_key_sets_it(tmp_path):
    """The profile docstring's DG1.feeder.r_ohm: its element was read as 'DG1.feeder'."""
    from mgflow.case.steps import apply_step
    from mgflow.studies.profile import read_profile

    path = tmp_path / "p.csv"
    path.write_text("hour,DG1.feeder.r_ohm\n0,0.2\n")
    case = mgflow.load_case(LAB)
    (step,) = read_profile(path, case)
    assert apply_step(case, step).dgs[0]["feeder"]["r_ohm"] == 0.2


def test_a_matpower_summary_is_in_mw_and_a_microgrids_in_kw():
    """case14 on its 100 MVA base: MATPOWER's runpf gives the slack 232.39 MW, -16.55 Mvar
    (the published solution of the IEEE 14-bus case); the lab microgrid stays in kW."""
    case = mgflow.load_case(CASE14)
    text = summary(mgflow.solve(case), "case14", case.base)
    row = next(line.split() for line in text.splitlines() if line.startswith("G1 "))
    assert float(row[3]) == pytest.approx(232.39, abs=0.005) and float(row[4]) == pytest.approx(-16.55, abs=0.005)
    assert "P MW" in text and "Q Mvar" in text and " kW" not in text and "kvar" not in text
    lab = mgflow.load_case(LAB)
    lab_text = summary(mgflow.solve(lab), "lab", lab.base)
    assert "P kW" in lab_text and "MW" not in lab_text
