"""What every input file is held to: UTF-8, YAML read by the schema's rules (no YAML 1.1
guesses, no key given twice, no nesting without end), CSV with unique columns and the
file's own line numbers, profiles with a label column."""

from __future__ import annotations

import json

import pytest
import yaml
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.case.reader import parse_number
from mgflow.dynamics.events import read_events
from mgflow.errors import CaseError
from mgflow.studies.profile import read_profile

LAB = CASES / "lab_3dg.yaml"


def _case_text():
    return LAB.read_text()


@pytest.mark.parametrize("name", ["bad\x00name.csv", "missing.csv", "."])
def test_a_table_file_that_cannot_be_read_is_named(tmp_path, name):
    """A table given as a file name that no file can have (a NUL character), that does not
    exist, or that is a directory: bad input naming the table, never a traceback."""
    # JSON's string is YAML's double-quoted one, which reads \u0000 as the NUL character
    (tmp_path / "case.yaml").write_text(
        f"mgflow: 1\nbase: {{s_kva: 10, v_kv: 0.4, f_hz: 50}}\nbuses: {json.dumps(name)}\n"
    )
    with pytest.raises(CaseError) as caught:
        mgflow.load_case(tmp_path / "case.yaml")
    assert caught.value.table == "buses" and "the CSV file" in str(caught.value)


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("case.yaml", "mgflow: 1\nname: caf\xe9\n".encode("latin-1")),
        ("case.m", b"function mpc = x\n% caf\xe9\n"),
        ("events.yaml", b"events:\n  - {t_s: 1, load: V2, p_kw: \xff}\n"),
        ("profile.csv", b"hour,V2.p_kw\n0,\xfe1\n"),
    ],
)
def test_files_that_are_not_utf8_are_named_with_the_line(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(CaseError, match=r"not UTF-8 text: byte 0x.. at line 2"):
        if name == "events.yaml":
            read_events(path)
        elif name == "profile.csv":
            read_profile(path, mgflow.load_case(LAB))
        else:
            mgflow.load_case(path)


def test_a_byte_order_mark_is_not_part_of_the_first_key(tmp_path):
    (tmp_path / "buses.csv").write_text("\ufeffid,vmin_pu\nPCC1,0.95\nPCC2,0.95\nPCC3,0.95\n", encoding="utf-8")
    text = _case_text().replace(
        "buses:\n  - {id: PCC1, vmin_pu: 0.95, vmax_pu: 1.05}\n  - {id: PCC2, vmin_pu: 0.95, vmax_pu: 1.05}\n"
        "  - {id: PCC3, vmin_pu: 0.95, vmax_pu: 1.05}\n",
        "buses: buses.csv\n",
    )
    path = tmp_path / "case.yaml"
    path.write_text("\ufeff" + text, encoding="utf-8")
    assert [b["id"] for b in mgflow.load_case(path).buses] == ["PCC1", "PCC2", "PCC3"]


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ("name: lab-3dg", "name: lab-3dg\nname: again", "key 'name' given twice"),
        ("  - {id: V2, bus: PCC2, p_kw: 1.5,", "  - {id: V2, bus: PCC2, p_kw: 1.5, p_kw: 9,", "key 'p_kw' given twice"),
        ("p_kw: 1.5,", "p_kw: 1:30,", "expected a number in kW, got '1:30'"),
        ("p_kw: 1.5,", "p_kw: 1_5,", "expected a number in kW, got '1_5'"),
        ("p_kw: 1.5,", "p_kw: 0x10,", "expected a number in kW, got '0x10'"),
        ("p_kw: 1.5,", "p_kw: .nan,", "expected a finite number"),
        ("{id: V2,", "{id: V.2,", "an id must not contain '.'"),
    ],
)
def test_yaml_scalars_follow_the_schema_not_yaml_1_1(tmp_path, old, new, words):
    text = _case_text()
    assert old in text
    path = tmp_path / "case.yaml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(CaseError, match=words):
        mgflow.load_case(path)


def test_ids_stay_as_written(tmp_path):
    text = _case_text().replace("PCC2", "010").replace("PCC3", "1:30")
    path = tmp_path / "case.yaml"
    path.write_text(text)
    assert [b["id"] for b in mgflow.load_case(path).buses] == ["PCC1", "010", "1:30"]


def test_deep_nesting_is_an_error_not_a_crash(tmp_path):
    path = tmp_path / "deep.yaml"
    path.write_text("mgflow: 1\nname: " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(CaseError, match="nested too deeply"):
        mgflow.load_case(path)


def test_csv_columns_must_be_unique_and_lines_are_the_files_own(tmp_path):
    text = _case_text().replace(
        "lines:\n  - {id: L12, from: PCC1, to: PCC2, r_ohm: 0.45, l_mh: 1.45}\n"
        "  - {id: L23, from: PCC2, to: PCC3, r_ohm: 0.45, l_mh: 1.45}\n",
        "lines: lines.csv\n",
    )
    path = tmp_path / "case.yaml"
    path.write_text(text)
    (tmp_path / "lines.csv").write_text("# a comment\n# another\nid,from,to,r_ohm,r_ohm\nL12,PCC1,PCC2,0.45,1\n")
    with pytest.raises(CaseError, match="line 3: column 'r_ohm' appears twice"):
        mgflow.load_case(path)
    (tmp_path / "lines.csv").write_text("# a comment\nid,from,to,r_ohm,l_mh\n# between\nL12,PCC1,PCC2,0.45\n")
    with pytest.raises(CaseError, match="line 4: 4 cells, the header has 5"):
        mgflow.load_case(path)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("hour;V2.p_kw\n0;1\n", "separated by commas, not ';'"),
        ("V2.p_kw,V2.q_kvar\n1,0.5\n", "the first column is the step label"),
        ("hour\n0\n", "at least one <id>.<key> column"),
        ("hour,V2.p_kw,V2.p_kw\n0,1,2\n", "appears twice"),
        ("hour,VV2.p_kw\n0,1\n", "did you mean 'V2'"),
        ("hour,V2.p_kv\n0,1\n", "did you mean V2.p_kw"),
        ("# note\nhour,V2.p_kw\n0,1_0\n", "line 3: expected a number"),
        ("hour,V2.p_kw\n# note\n0,1\n", r"line 2 has 1 cells.*a comment line goes before the header"),
        ("hour,DG1.s_max_kva\n0,-1\n", r"profile\[0\]\.DG1\.s_max_kva"),
        ("hour,V2.p_kw\n0,1\n1,2\n0,3\n", r"'0' labels data rows 1 and 3"),
    ],
)
def test_profiles_need_a_label_column_and_known_columns(tmp_path, text, words):
    path = tmp_path / "p.csv"
    path.write_text(text)
    with pytest.raises(CaseError, match=words):
        read_profile(path, mgflow.load_case(LAB))


def test_a_negative_load_is_one_rule_for_profiles_and_with_values(tmp_path):
    case = mgflow.load_case(LAB)
    with pytest.raises(CaseError, match="a load cannot be negative"):
        case.with_values([("V2", "p_kw", -1.0)])
    path = tmp_path / "p.csv"
    path.write_text("hour,V2.p_kw\n0,-1\n")
    with pytest.raises(CaseError, match="a load cannot be negative"):
        read_profile(path, case)


@given(st.floats(allow_nan=False, allow_infinity=False))
@settings(max_examples=200)
def test_numbers_written_by_python_read_back(value):
    assert parse_number(repr(value)) == value


@given(st.text(alphabet="0123456789._:xXeE+-", min_size=1, max_size=8))
@settings(max_examples=300)
def test_number_text_is_decimal_or_refused(text):
    number = parse_number(text)
    if number is not None:
        assert float(text) == number
        assert "_" not in text and ":" not in text and "x" not in text.lower()


def test_shipped_cases_read_the_same_as_yaml_1_1_would(shipped_case):
    # the strict reader changes nothing for a case written with plain numbers
    source = shipped_case.source
    if not source.endswith(".yaml"):
        return
    with open(source, encoding="utf-8") as handle:
        data = yaml.safe_load(handle)
    assert shipped_case.name == str(data["name"])
    assert shipped_case.base["s_kva"] == float(data["base"]["s_kva"])


@pytest.mark.parametrize("value", ["1e16", "-2e300", "1.3407807929942597e+154", "1.1e-236", "-3e-16"])
def test_numbers_beyond_any_network_are_refused(tmp_path, value):
    text = _case_text().replace("p_kw: 1.5,", f"p_kw: {value},")
    path = tmp_path / "case.yaml"
    path.write_text(text)
    with pytest.raises(CaseError, match="beyond any microgrid or power system"):
        mgflow.load_case(path)
