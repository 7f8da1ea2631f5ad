"""``mgflow check`` holds a result to the case's constraints (README, the EOPF: the
decision box, S <= s_max_kva, bus vmin_pu/vmax_pu, the opf.f_hz band), never to limits
the result carries: a limit drawn just inside or outside the optimum's own value must
pass or fail by that value alone, whatever keys the result has lost."""

from __future__ import annotations

import copy
import json
import math
from typing import Any

import pytest
from click.testing import CliRunner
from conftest import CASES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.case.model import Case
from mgflow.cli import main
from mgflow.opf.optimize import check_result, optimize
from mgflow.opf.result_file import load_result

pytest.importorskip("casadi")

LAB = CASES / "lab_3dg.yaml"
# keys of the result that the check must not need: deleting them changes no verdict
OPTIONAL_UNIT_KEYS = ("s_kva", "s_max_kva", "p_in_kw", "efficiency")
OPTIONAL_KEYS = ("status", "message", "f_eta", "f_v", "solver", "check", "stability", "warnings", "timings_s")


@pytest.fixture(scope="module")
def lab() -> Case:
    return mgflow.load_case(LAB)


@pytest.fixture(scope="module")
def optimum(lab: Case) -> dict[str, Any]:
    result = optimize(lab, stability_check=False)
    assert result.optimal and result.check["passed"], result.check
    return json.loads(json.dumps(result.to_dict()))


def _with(case: Case, edit: Any) -> Case:
    data = case.to_dict()
    edit(data)
    return Case.from_dict(data, case.source)


def _limited(case: Case, optimum: dict[str, Any], kind: str, index: int, share: float) -> Case:
    """The case with one limit moved to ``share`` (relative) beyond the optimum's own value
    of the constrained quantity: share > 0 leaves room, share < 0 cuts into it."""
    if kind == "s_max_kva":
        unit = optimum["dgs"][index]
        s_kva = math.hypot(unit["p_kw"], unit["q_kvar"])
        return case.with_values([(unit["id"], "s_max_kva", s_kva * (1 + share))])
    if kind in ("vmax_pu", "vmin_pu"):
        bus = optimum["buses"][index]
        if bus["id"] not in {b["id"] for b in case.buses}:
            bus = optimum["buses"][0]
        sign = 1 if kind == "vmax_pu" else -1
        # The bus's other limit is set 10 % clear of its |V|: the moved one may cross where it
        # was (vmax 0.9498 below vmin 0.95 made the case invalid), and the check of it passes.
        other = "vmin_pu" if kind == "vmax_pu" else "vmax_pu"
        return case.with_values(
            [(bus["id"], kind, bus["v_pu"] * (1 + sign * share)), (bus["id"], other, bus["v_pu"] * (1 - sign * 0.1))]
        )
    f_hz = optimum["frequency_hz"]
    # an odd index moves the band's upper end, an even one its lower end
    low, high = (0.9 * f_hz, f_hz * (1 + share)) if index % 2 else (f_hz * (1 - share), 1.1 * f_hz)
    return _with(case, lambda data: data.setdefault("opf", {}).update(f_hz=[low, high]))


KINDS = ("s_max_kva", "vmax_pu", "vmin_pu", "opf.f_hz")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    kind=st.sampled_from(KINDS),
    index=st.integers(0, 2),
    share=st.floats(1e-4, 0.05) | st.floats(-0.05, -1e-4),
    dropped=st.sets(st.sampled_from(OPTIONAL_UNIT_KEYS)),
)
def test_a_limit_of_the_case_passes_or_fails_by_the_optimums_own_value(lab, optimum, kind, index, share, dropped):
    """Truth: the constrained quantity of the optimum (S = |P + jQ| of a unit, |V| of a bus,
    the frequency) against the case's limit; the result's own s_max_kva is deleted or not."""
    case = _limited(lab, optimum, kind, index, share)
    reported = copy.deepcopy(optimum)
    for unit in reported["dgs"]:
        for key in dropped:
            unit.pop(key)
    report = check_result(reported, case)
    named = [p for p in report["problems"] if p.startswith(f"{kind}:")]
    if share > 0:
        assert report["passed"], report["problems"]
    else:
        assert not report["passed"] and len(named) == 1 and report["problems"] == named, report["problems"]
        assert "reported" in named[0] and "recomputed" in named[0]


@pytest.mark.parametrize("kind", KINDS)
def test_check_exits_1_naming_the_constraint_the_result_breaks(tmp_path, lab, optimum, kind):
    """The CLI on a case whose limit the optimum crosses by 1 %, the result's own s_max_kva
    (the limit the old check read) deleted."""
    case = _limited(lab, optimum, kind, 1, -0.01)
    case_path = tmp_path / "case.yaml"
    case_path.write_text(json.dumps(case.to_dict()))
    reported = copy.deepcopy(optimum)
    for unit in reported["dgs"]:
        unit.pop("s_max_kva")
    result_path = tmp_path / "result.json"
    result_path.write_text(json.dumps(reported))
    run = CliRunner().invoke(main, ["check", str(result_path), str(case_path)])
    assert run.exit_code == 1, run.output
    assert f"problem: {kind}:" in run.output and "FAILED" in run.output


def test_an_untampered_result_passes_the_cli(tmp_path, optimum):
    path = tmp_path / "result.json"
    path.write_text(json.dumps(optimum))
    run = CliRunner().invoke(main, ["check", str(path), str(LAB)])
    assert run.exit_code == 0, run.output
    assert "PASSED" in run.output


@pytest.mark.parametrize(
    ("tamper", "named"),
    [
        # the reported operating point pushed beyond a limit of lab_3dg (0.95-1.05 p.u., 2.5 kVA)
        (lambda d: d["buses"][1].update(v_pu=1.06), "vmax_pu: bus PCC2 |V| above 1.05 p.u.: 1.06 p.u. reported"),
        (lambda d: d["buses"][0].update(v_pu=0.94), "vmin_pu: bus PCC1 |V| below 0.95 p.u.: 0.94 p.u. reported"),
        (lambda d: d["dgs"][2].update(p_kw=2.6, s_kva=1.0, s_max_kva=99.0), "s_max_kva: unit DG3 S above 2.5 kVA"),
        # a decision beyond the opf.bounds box (kp in [1e-6, 1e-4])
        (lambda d: d["dgs"][0].update(kp=2e-4), "opf.bounds: unit DG1 kp 0.0002 outside [1e-06, 0.0001]"),
    ],
)
def test_a_value_of_the_result_beyond_its_bound_fails_naming_it(optimum, lab, tamper, named):
    reported = copy.deepcopy(optimum)
    tamper(reported)
    report = check_result(reported, lab)
    assert not report["passed"]
    assert any(p.startswith(named) for p in report["problems"]), report["problems"]


def test_the_frequency_band_is_checked_on_the_reported_value_too(optimum, lab):
    f_hz = optimum["frequency_hz"]
    case = _with(lab, lambda data: data["opf"].update(f_hz=[f_hz - 0.01, f_hz + 0.01]))
    assert check_result(optimum, case)["passed"]
    reported = copy.deepcopy(optimum)
    reported["frequency_hz"] = f_hz + 0.02
    problems = check_result(reported, case)["problems"]
    assert any(p.startswith("opf.f_hz: the frequency above") for p in problems), problems


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(top=st.sets(st.sampled_from(OPTIONAL_KEYS)), unit=st.sets(st.sampled_from(OPTIONAL_UNIT_KEYS)))
def test_deleting_what_the_check_does_not_read_changes_no_verdict(lab, optimum, top, unit):
    """Against lab_3dg the optimum passes, against a capacity cut 1 % below DG2's S it
    fails on that capacity alone, whichever of these keys the file lost."""
    reported = copy.deepcopy(optimum)
    for key in top:
        reported.pop(key)
    for row in reported["dgs"]:
        for key in unit:
            row.pop(key)
    assert check_result(reported, lab)["passed"]
    problems = check_result(reported, _limited(lab, optimum, "s_max_kva", 1, -0.01))["problems"]
    assert len(problems) == 1 and problems[0].startswith("s_max_kva: unit DG2 S above"), problems


@pytest.mark.parametrize(
    ("table", "key"),
    [("dgs", k) for k in ("kp", "kq", "v_set_pu", "p_kw", "q_kvar")]
    + [
        ("buses", "v_pu"),
        ("buses", "angle_deg"),
    ],
)
def test_deleting_what_the_check_reads_is_bad_input_naming_the_key(tmp_path, lab, optimum, table, key):
    reported = copy.deepcopy(optimum)
    reported[table][-1].pop(key)
    path = tmp_path / "r.json"
    path.write_text(json.dumps(reported))
    with pytest.raises(mgflow.CaseError) as error:
        load_result(path, lab)
    assert (error.value.table, error.value.key) == (table, key)
    run = CliRunner().invoke(main, ["check", str(path), str(LAB)])
    assert run.exit_code == 2 and f"{key}: missing" in run.output


def test_a_result_without_a_node_of_the_case_is_bad_input(tmp_path, lab, optimum):
    reported = copy.deepcopy(optimum)
    dropped = reported["buses"].pop()["id"]
    path = tmp_path / "r.json"
    path.write_text(json.dumps(reported))
    with pytest.raises(mgflow.CaseError, match=f"no row for the case's nodes {dropped}"):
        load_result(path, lab)


def test_check_reports_each_quantity_in_one_unit(lab, optimum):
    """The differences and the tolerance of each quantity share its unit; 1e-6 p.u. of the
    lab's 10 kVA / 50 Hz base is 1e-2 W and 5e-5 Hz."""
    report = check_result(optimum, lab)
    assert set(report["max_error"]) == set(report["tolerance"]) - {"s_kva"}
    assert report["tolerance"]["p_kw"] == pytest.approx(1e-5)
    assert report["tolerance"]["frequency_hz"] == pytest.approx(5e-5)
    assert report["tolerance"]["angle_deg"] == pytest.approx(math.degrees(1e-6))
