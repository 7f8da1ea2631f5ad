"""Bad input: one test per validation rule, through the command line (exit code 2)."""

from __future__ import annotations

import copy

import pytest
import yaml
from click.testing import CliRunner
from conftest import CASES

from mgflow.cli import main


def _base_case():
    return {
        "mgflow": 1,
        "name": "v",
        "base": {"s_kva": 10, "v_kv": 0.4, "f_hz": 50},
        "buses": [{"id": "A"}, {"id": "B"}],
        "lines": [{"id": "L1", "from": "A", "to": "B", "r_ohm": 0.2, "l_mh": 0.5}],
        "loads": [{"id": "LD", "bus": "B", "p_kw": 3, "q_kvar": 1}],
        "dgs": [
            {"id": "G1", "bus": "A", "control": "hierarchical", "kp": 1e-5, "kq": 1e-3},
            {"id": "G2", "bus": "B", "control": "hierarchical", "kp": 1e-5, "kq": 1e-3},
        ],
        "secondary": {
            "frequency": {"bus": "B", "ki": 4.0, "angle0_deg": 90},
            "voltage": [{"bus": "B", "v_ref_pu": 1.0, "dgs": ["G1", "G2"]}],
        },
    }


def run(tmp_path, data, *args):
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return CliRunner().invoke(main, ["solve", str(path), *args])


def test_the_base_case_is_valid(tmp_path):
    result = run(tmp_path, _base_case())
    assert result.exit_code == 0, result.output


def _expect_error(tmp_path, data, *fragments):
    result = run(tmp_path, data)
    assert result.exit_code == 2, result.output
    assert isinstance(result.exception, SystemExit)
    message = result.output
    assert "Traceback" not in message
    for fragment in fragments:
        assert fragment in message, message
    return message


def mutate(change):
    data = _base_case()
    change(data)
    return data


RULES = {
    "unknown key": (lambda d: d["lines"][0].update(r_ohms=0.1), ["lines[L1].r_ohms", "did you mean 'r_ohm'"]),
    "duplicate id": (lambda d: d["loads"][0].update(id="L1"), ["loads[L1].id", "duplicate id"]),
    "unknown bus": (lambda d: d["loads"][0].update(bus="Z"), ["loads[LD].bus", "unknown bus 'Z'"]),
    "negative inductance": (lambda d: d["lines"][0].update(l_mh=-0.5), ["lines[L1].l_mh", ">= 0"]),
    "zero impedance": (lambda d: d["lines"][0].update(r_ohm=0, l_mh=0), ["lines[L1].r_ohm", "impedance is zero"]),
    "non-positive droop gain": (lambda d: d["dgs"][0].update(kp=0), ["dgs[G1].kp", "> 0"]),
    "negative kq": (lambda d: d["dgs"][1].update(kq=-1e-3), ["dgs[G2].kq", "> 0"]),
    "text for a number": (lambda d: d["dgs"][1].update(kq="1e-3 V/var"), ["dgs[G2].kq", "expected a number"]),
    "nan": (lambda d: d["loads"][0].update(p_kw=float("nan")), ["loads[LD].p_kw", "finite"]),
    "unknown control": (lambda d: d["dgs"][0].update(control="vsm"), ["dgs[G1].control", "droop, hierarchical"]),
    "missing required key": (lambda d: d["dgs"][0].pop("kq"), ["dgs[G1].kq", "required"]),
    "bus connected to nothing": (lambda d: d["buses"].append({"id": "C"}), ["buses[C]", "connected to nothing"]),
    "island without grid-forming unit": (
        lambda d: (
            d["buses"].extend([{"id": "C"}, {"id": "D"}]),
            d["lines"].append({"id": "L2", "from": "C", "to": "D", "r_ohm": 1}),
            d["loads"].append({"id": "LC", "bus": "D", "p_kw": 1}),
        ),
        ["island without a grid-forming unit", "buses C, D"],
    ),
    "slack with hierarchical units": (
        lambda d: d.update(sources=[{"id": "GRID", "bus": "A", "kind": "slack"}]),
        ["sources[GRID].kind", "slack source cannot be combined with hierarchical"],
    ),
    "controller naming an unknown unit": (
        lambda d: d["secondary"]["voltage"][0]["dgs"].append("G9"),
        ["secondary.voltage[B].dgs", "unknown unit 'G9'"],
    ),
    "unit in two voltage controllers": (
        lambda d: d["secondary"]["voltage"].append({"bus": "A", "v_ref_pu": 1.0, "dgs": ["G1"]}),
        ["secondary.voltage[A].dgs", "already driven"],
    ),
    "restoration bus that does not exist": (
        lambda d: d["secondary"]["voltage"][0].update(bus="Q"),
        ["secondary.voltage[Q].bus", "unknown bus 'Q'"],
    ),
    "frequency restoration bus that does not exist": (
        lambda d: d["secondary"]["frequency"].update(bus="Q"),
        ["secondary[frequency].bus", "unknown bus 'Q'"],
    ),
    "hierarchical units without secondary": (lambda d: d.pop("secondary"), ["dgs[G1].control", "no secondary section"]),
    "a droop unit driven by a voltage controller": (
        lambda d: d["dgs"][0].update(control="droop"),
        ["secondary.voltage[B].dgs", "control: droop"],
    ),
    "wrong format version": (lambda d: d.update(mgflow=2), ["mgflow", "version"]),
    "pv source without v_pu": (
        lambda d: d.update(sources=[{"id": "S", "bus": "B", "kind": "pv", "p_kw": 1}]),
        ["sources[S].v_pu", "needs v_pu"],
    ),
    "load both power and impedance": (lambda d: d["loads"][0].update(r_ohm=10), ["loads[LD].r_ohm", "not both"]),
}


@pytest.mark.parametrize("rule", list(RULES))
def test_each_rule_names_the_row_and_the_key(tmp_path, rule):
    change, fragments = RULES[rule]
    _expect_error(tmp_path, mutate(change), "case.yaml", *fragments)


def test_yaml_exponents_without_a_dot_are_numbers(tmp_path):
    # YAML 1.1 reads 1e-3 as text; it is still the number 0.001.
    path = tmp_path / "case.yaml"
    text = yaml.safe_dump(_base_case(), sort_keys=False).replace("kq: 0.001", "kq: 1e-3")
    assert "kq: 1e-3" in text
    path.write_text(text)
    result = CliRunner().invoke(main, ["solve", str(path), "--json"])
    assert result.exit_code == 0, result.output


def test_all_key_problems_are_reported_at_once(tmp_path):
    def two(d):
        d["lines"][0]["l_mh"] = -1
        d["dgs"][1]["kp"] = 0

    message = _expect_error(tmp_path, mutate(two), "lines[L1].l_mh", "dgs[G2].kp")
    assert message.count("error:") == 2


def test_all_rule_problems_are_reported_at_once(tmp_path):
    def two(d):
        d["loads"][0]["bus"] = "Z"
        d["buses"].append({"id": "C"})

    message = _expect_error(tmp_path, mutate(two), "loads[LD].bus", "buses[C]")
    assert message.count("error:") >= 2


def test_csv_table_errors_name_the_file_row_and_key(tmp_path):
    (tmp_path / "lines.csv").write_text("id,from,to,r_ohm,l_mh\nL1,A,B,0.2,abc\n")
    data = _base_case()
    data["lines"] = "lines.csv"
    message = _expect_error(tmp_path, data, "lines[L1].l_mh", "expected a number")
    assert "'abc'" in message


def test_csv_table_with_a_ragged_row(tmp_path):
    (tmp_path / "lines.csv").write_text("id,from,to,r_ohm\nL1,A,B\n")
    data = _base_case()
    data["lines"] = "lines.csv"
    _expect_error(tmp_path, data, "lines.csv line 2", "3 cells")


def test_missing_csv_file(tmp_path):
    data = _base_case()
    data["lines"] = "nowhere.csv"
    _expect_error(tmp_path, data, "cannot read the CSV file", "nowhere.csv")


def test_missing_case_file_and_broken_yaml(tmp_path):
    result = CliRunner().invoke(main, ["solve", str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2 and "cannot read" in result.output
    path = tmp_path / "broken.yaml"
    path.write_text("mgflow: 1\nbuses: [\n")
    result = CliRunner().invoke(main, ["solve", str(path)])
    assert result.exit_code == 2 and "not valid YAML" in result.output


def test_shipped_case_errors_point_into_the_csv_backed_table(tmp_path):
    text = (CASES / "hierarchical_12bus.yaml").read_text().replace("kp: 0.625e-5", "kp: -0.625e-5")
    (tmp_path / "12bus").mkdir()
    for name in ("buses", "lines", "loads", "sources"):
        (tmp_path / "12bus" / f"{name}.csv").write_text((CASES / "12bus" / f"{name}.csv").read_text())
    path = tmp_path / "h.yaml"
    path.write_text(text)
    result = CliRunner().invoke(main, ["solve", str(path)])
    assert result.exit_code == 2 and "dgs[DG3].kp" in result.output


def test_base_case_is_not_changed_by_mutations():
    before = copy.deepcopy(_base_case())
    mutate(lambda d: d["dgs"][0].update(kp=0))
    assert _base_case() == before


def test_values_in_ohm_and_units_need_a_voltage_base(tmp_path):
    data = _base_case()
    del data["base"]["v_kv"]
    result = run(tmp_path, data)
    assert result.exit_code == 2
    assert "lines[L1].r_ohm: r_ohm needs the voltage base of bus 'A'" in result.output
    assert "dgs[G1].bus" in result.output


def test_a_case_without_voltage_base_reports_no_kv(tmp_path):
    import json

    data = {
        "mgflow": 1,
        "name": "pu",
        "base": {"s_kva": 100, "f_hz": 50},
        "buses": [{"id": "A"}, {"id": "B", "v_base_kv": 11}],
        "lines": [{"id": "L1", "from": "A", "to": "B", "r_pu": 0.01, "x_pu": 0.05}],
        "loads": [{"id": "LD", "bus": "B", "p_kw": 3, "q_kvar": 1}],
        "sources": [{"id": "S", "bus": "A", "kind": "slack", "v_pu": 1.0}],
    }
    result = run(tmp_path, data, "--json")
    assert result.exit_code == 0, result.output
    buses = {b["id"]: b for b in json.loads(result.output)["buses"]}
    assert buses["A"]["v_kv"] is None
    assert buses["B"]["v_kv"] == 11 * buses["B"]["v_pu"]


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda d: d["buses"][0].update(vmin_pu=1.1, vmax_pu=0.9), "buses[A].vmin_pu: vmin_pu 1.1 is above vmax_pu"),
        (
            lambda d: d["dgs"][0].update(efficiency={"a1": 7.3, "a0": -0.08, "b1": 5.85, "b0": 0}),
            "dgs[G1].efficiency.b0: b0 must be > 0",
        ),
        (
            lambda d: d["dgs"][0].update(efficiency={"a1": 9.0, "a0": 0.5, "b1": 0.1, "b0": 0.3}),
            "dgs[G1].efficiency: eta = ",
        ),
        (lambda d: d.update(opf={"bounds": {"kp": [0, 1e-4]}}), "opf[bounds].kp: the lower bound must be > 0"),
        (lambda d: d.update(opf={"f_hz": [60, 61]}), "is far from the case's f* = 50 Hz"),
    ],
)
def test_settings_no_unit_can_have(tmp_path, change, words):
    data = _base_case()
    data["dgs"][0]["s_max_kva"] = 5
    change(data)
    result = run(tmp_path, data)
    assert result.exit_code == 2
    assert words in result.output


def test_opf_of_one_bus_without_branches(tmp_path):
    data = {
        "mgflow": 1,
        "name": "one",
        "base": {"s_kva": 10, "v_kv": 0.4, "f_hz": 50},
        "buses": [{"id": "A"}],
        "loads": [{"id": "L", "bus": "A", "p_kw": 2, "q_kvar": 1}],
        "dgs": [{"id": "G", "bus": "A", "control": "droop", "kp": 1.25e-5, "kq": 1e-3, "s_max_kva": 5}],
    }
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(data))
    result = CliRunner().invoke(main, ["opf", str(path), "--json"])
    assert result.exit_code == 0, result.output
    import json

    solved = json.loads(result.stdout)
    # one unit feeds the load alone: P = 2 kW, Q = 1 kvar whatever its settings
    assert solved["dgs"][0]["p_kw"] == pytest.approx(2.0, abs=1e-6)
    assert solved["dgs"][0]["q_kvar"] == pytest.approx(1.0, abs=1e-6)


def test_nested_tables_are_named_by_their_full_path(tmp_path):
    data = _base_case()
    data["secondary"]["voltage"] = 5
    result = run(tmp_path, data)
    assert "secondary.voltage: expected a list of rows" in result.output
    data = _base_case()
    data["secondary"]["voltage"][0]["v_ref"] = 1.0
    result = run(tmp_path, data)
    assert "secondary.voltage[B].v_ref: unknown key; did you mean 'v_ref_pu'?" in result.output


def test_a_huge_number_is_shown_short(tmp_path):
    data = _base_case()
    data["loads"][0]["p_kw"] = 1e308
    result = run(tmp_path, data)
    assert result.exit_code == 2 and "beyond any microgrid" in result.output
    assert max(len(word) for word in result.output.split() if "/" not in word) < 60


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ("v_kv: 0.4", "v_kv: 400", "is base.v_kv in kV (400 V is 0.4)"),
        ("p_kw: 1.5, q_kvar: 0.8", "p_kw: 150, q_kvar: 80", "times the units' capacity 7.5 kVA"),
    ],
)
def test_a_divergence_says_what_is_implausible(tmp_path, old, new, words):
    text = (CASES / "lab_3dg.yaml").read_text()
    assert old in text
    path = tmp_path / "case.yaml"
    path.write_text(text.replace(old, new))
    result = CliRunner().invoke(main, ["solve", str(path)])
    assert result.exit_code == 1
    assert "implausible: " in result.output and words in result.output


def test_a_divergence_without_a_voltage_base_says_what_is_implausible_without_a_warning(tmp_path):
    """MATPOWER's baseKV 0: no voltage base, impedances in p.u.; a diverging case names the
    impedance it finds implausible on the power base alone (no NaN kV, no RuntimeWarning)."""
    import warnings

    from conftest import make_case

    import mgflow

    case = make_case(
        buses=[{"id": "S"}, {"id": "B"}],
        lines=[{"id": "L", "from": "S", "to": "B", "r_pu": 30.0, "x_pu": 40.0}],
        loads=[{"id": "P", "bus": "B", "p_kw": 50.0}],
        sources=[{"id": "GRID", "bus": "S", "kind": "slack"}],
    ).to_dict()
    del case["base"]["v_kv"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(mgflow.ConvergenceError) as caught:
            mgflow.solve(mgflow.Case.from_dict(case))
    assert "median impedance is 50 p.u. on a base of 10 kVA" in str(caught.value)
