"""Bad inputs a user writes into an unbalanced YAML case or an OpenDSS script: each class is
refused with a CaseError naming the file, the table (or script line), the row and the key, and
``mgflow solve`` exits 2 with that message and no traceback (never 70, a bug)."""

from __future__ import annotations

import copy
import errno
import os
from pathlib import Path
from typing import Any

import pytest
import yaml
from click.testing import CliRunner

from mgflow.case.unbalanced import circuit_from_data, read_unbalanced
from mgflow.cli import main
from mgflow.dss import read_dss
from mgflow.errors import CaseError
from mgflow.unbalanced.from_dss import solve_dss

# A 4-bus LV feeder: a Dyn transformer with a regulator, a four-wire line, single-phase loads
# on each phase and a delta load across a-b.
CASE: dict[str, Any] = {
    "mgflow": 1,
    "name": "bad-inputs",
    "base": {"f_hz": 50, "v_kv": 11, "v_bases_kv": [11, 0.4]},
    "buses": [{"id": "src"}, {"id": "mv"}, {"id": "lv", "phases": "abcn"}, {"id": "lv2", "phases": "abcn"}],
    "sources": [{"id": "grid", "bus": "src", "kind": "slack", "v_pu": 1.0}],
    "lines": [
        {"id": "mvline", "from": "src", "to": "mv", "length_km": 2.0, "r1_ohm_per_km": 0.3, "x1_ohm_per_km": 0.35},
        {"id": "lvline", "from": "lv", "to": "lv2", "phases": "abcn", "length_km": 0.3, "linecode": "lv4w"},
    ],
    "linecodes": [
        {
            "id": "lv4w",
            "r_matrix_ohm_per_km": [[0.32], [0.0, 0.32], [0.0, 0.0, 0.32], [0.0, 0.0, 0.0, 0.32]],
            "x_matrix_ohm_per_km": [[0.08], [0.02, 0.08], [0.02, 0.02, 0.08], [0.02, 0.02, 0.02, 0.08]],
        }
    ],
    "transformers": [
        {
            "id": "tx",
            "w1": {"bus": "mv", "conn": "delta", "kv": 11, "kva": 400},
            "w2": {"bus": "lv", "phases": "abcn", "conn": "wye", "kv": 0.4, "kva": 400, "rneut_ohm": 0},
        }
    ],
    "regulators": [{"id": "reg", "transformer": "tx", "winding": 2, "pt_ratio": 1.925}],
    "loads": [
        {"id": "la", "bus": "lv2", "phases": "an", "v_kv": 0.231, "p_kw": 40, "q_kvar": 10},
        {"id": "lb", "bus": "lv2", "phases": "bn", "v_kv": 0.231, "p_kw": 15, "q_kvar": 5},
        {"id": "lab", "bus": "lv", "phases": "ab", "conn": "delta", "v_kv": 0.4, "p_kw": 20, "q_kvar": 5},
        {"id": "l3", "bus": "lv2", "phases": "abc", "conn": "delta", "v_kv": 0.4, "p_kw": 9},
    ],
}


def _case(**rows: dict[str, Any]) -> dict[str, Any]:
    """The case with the named loads' keys replaced (a key set to None is removed)."""
    data = copy.deepcopy(CASE)
    for row in data["loads"]:
        for key, value in rows.get(row["id"], {}).items():
            if value is None:
                row.pop(key, None)
            else:
                row[key] = value
    return data


def _solve_exit(path: Path) -> tuple[int, str]:
    run = CliRunner().invoke(main, ["solve", str(path)])
    assert "Traceback" not in run.output
    return run.exit_code, run.output


def _refused_edit(tmp_path: Path, old: str, new: str) -> tuple[Path, str]:
    """SCRIPT with ``old`` edited to ``new``, solved: exit 2, its path and what it printed."""
    assert old in SCRIPT
    path = tmp_path / "feeder.dss"
    path.write_text(SCRIPT.replace(old, new, 1))
    code, output = _solve_exit(path)
    assert code == 2, output
    return path, output


def test_the_base_case_solves() -> None:
    circuit_from_data(CASE, "base.yaml")  # every case below differs from it by one mistake


# --- a CSV table holding a value and its parts (p_kw and p_kw.a), each row filling one -----------


@pytest.mark.parametrize(
    "header",
    [
        "id,bus,phases,conn,v_kv,p_kw,p_kw.a,p_kw.b,q_kvar,q_kvar.ab",
        "id,bus,phases,conn,v_kv,p_kw.a,p_kw.b,p_kw,q_kvar.ab,q_kvar",  # the parts first
    ],
)
def test_a_csv_table_may_give_some_rows_totals_and_others_parts(tmp_path: Path, header: str) -> None:
    rows = {  # the column -> cell of each load; the same loads as YAML rows are the reference
        "la": {"id": "la", "bus": "lv2", "phases": "abn", "conn": "wye", "v_kv": 0.4, "p_kw.a": 30, "p_kw.b": 12},
        "lab": {"id": "lab", "bus": "lv", "phases": "ab", "conn": "delta", "v_kv": 0.4, "p_kw": 20, "q_kvar.ab": 5},
        "l3": {"id": "l3", "bus": "lv2", "phases": "abc", "conn": "delta", "v_kv": 0.4, "p_kw": 9, "q_kvar": 3},
    }
    columns = header.split(",")
    lines = [header] + [",".join(str(r.get(c, "")) for c in columns) for r in rows.values()]
    (tmp_path / "loads.csv").write_text("\n".join(lines) + "\n")
    data = copy.deepcopy(CASE)
    data["loads"] = "loads.csv"
    (tmp_path / "csv.yaml").write_text(yaml.safe_dump(data))
    data["loads"] = [
        {"id": "la", "bus": "lv2", "phases": "abn", "v_kv": 0.4, "p_kw": {"a": 30, "b": 12}},
        {"id": "lab", "bus": "lv", "phases": "ab", "conn": "delta", "v_kv": 0.4, "p_kw": 20, "q_kvar": {"ab": 5}},
        {"id": "l3", "bus": "lv2", "phases": "abc", "conn": "delta", "v_kv": 0.4, "p_kw": 9, "q_kvar": 3},
    ]
    (tmp_path / "rows.yaml").write_text(yaml.safe_dump(data))
    assert read_unbalanced(tmp_path / "csv.yaml").injections == read_unbalanced(tmp_path / "rows.yaml").injections
    code, output = _solve_exit(tmp_path / "csv.yaml")
    assert code == 0, output


# --- a per-phase mapping naming a unit the element does not have --------------------------------

_UNITS = {"la": ["a"], "lb": ["b"], "lab": ["ab"], "l3": ["ab", "bc", "ca"]}


@pytest.mark.parametrize(
    ("load", "key", "mapping"),
    [
        ("la", "p_kw", {"a": 30, "d": 5}),  # no such phase
        ("la", "q_kvar", {"b": 3}),  # a phase of the bus, not of the load
        ("lb", "p_kw", {"bc": 3}),  # a delta pair on a wye load
        ("lab", "p_kw", {"a": 20}),  # a wye letter on a delta load: nothing else named
        ("lab", "q_kvar", {"bc": 5}),  # a pair of the ring, not of this open pair
        ("l3", "p_kw", {"ab": 3, "ba": 3}),  # a pair in the other order
        ("l3", "q_kvar", {"n": 1}),
    ],
)
def test_a_per_phase_mapping_naming_a_unit_the_element_lacks_names_its_units(
    load: str, key: str, mapping: dict[str, float]
) -> None:
    data = _case(**{load: {key: mapping}})
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    error = caught.value
    assert (error.file, error.table, error.row, error.key) == ("case.yaml", "loads", load, key)
    unknown = sorted(set(mapping) - set(_UNITS[load]))
    assert error.message == (f"{', '.join(unknown)}: not a unit of this element (its units: {', '.join(_UNITS[load])})")


def test_a_per_phase_mapping_of_a_pq_source_is_checked_the_same_way() -> None:
    data = copy.deepcopy(CASE)
    data["sources"].append({"id": "pv", "bus": "lv2", "phases": "abc", "conn": "delta", "kind": "pq",
                            "v_kv": 0.4, "p_kw": {"ab": 3, "a": 1}})  # fmt: skip
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    assert (caught.value.table, caught.value.row, caught.value.key) == ("sources", "pv", "p_kw")
    assert "its units: ab, bc, ca" in caught.value.message


# --- a linecode's data wrong for the line using it: the linecode's row is named -----------------


def _edit(row: dict[str, Any], change: dict[str, Any]) -> None:
    """Set each key of ``change`` on the row; None removes the key."""
    for key, value in change.items():
        if value is None:
            row.pop(key)
        else:
            row[key] = value


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"r_matrix_ohm_per_km": [[0.3], [0.0, 0.3], [0.0, 0.0, 0.3]]}, "r_matrix_ohm_per_km"),  # 3x3 on 4 wires
        ({"x_matrix_ohm_per_km": None}, "x_matrix_ohm_per_km"),  # r without x
        ({"r1_ohm_per_km": 0.3}, "r1_ohm_per_km"),  # matrices and sequence data
    ],
)
def test_a_linecode_wrong_for_its_line_names_the_linecode_and_the_line(change: dict[str, Any], key: str) -> None:
    data = copy.deepcopy(CASE)
    _edit(data["linecodes"][0], change)
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    error = caught.value
    assert (error.table, error.row, error.key) == ("linecodes", "lv4w", key)
    assert "'lvline'" in error.message


def test_a_line_s_own_data_wrong_names_the_line() -> None:
    data = copy.deepcopy(CASE)
    data["lines"][0]["x1_ohm_per_km"] = None
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    assert (caught.value.table, caught.value.row, caught.value.key) == ("lines", "mvline", "x1_ohm_per_km")


def test_the_yaml_file_solves_by_the_command(tmp_path: Path) -> None:
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(CASE))
    assert read_unbalanced(path).name == "bad-inputs"
    code, output = _solve_exit(path)
    assert code == 0, output


# --- a line with no series impedance (it would be a division by zero, exit 70) ------------------

_ZERO_4X4 = [[0.0], [0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]


@pytest.mark.parametrize(
    ("line", "change", "key"),
    [
        ("lvline", {"length_km": 0}, "length_km"),  # by a linecode
        ("mvline", {"length_km": 0}, "length_km"),  # by sequence data
        ("mvline", {"r1_ohm_per_km": 0, "x1_ohm_per_km": 0}, "r1_ohm_per_km"),
        ("lvline", {"linecode": None, "r_matrix_ohm_per_km": _ZERO_4X4, "x_matrix_ohm_per_km": _ZERO_4X4},
         "r_matrix_ohm_per_km"),
    ],
)  # fmt: skip
def test_a_line_without_series_impedance_is_refused(
    tmp_path: Path, line: str, change: dict[str, Any], key: str
) -> None:
    data = copy.deepcopy(CASE)
    _edit(next(r for r in data["lines"] if r["id"] == line), change)
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    assert (caught.value.table, caught.value.row, caught.value.key) == ("lines", line, key)
    assert "singular" in caught.value.message
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(data))
    assert _solve_exit(path)[0] == 2


def test_a_linecode_of_zero_impedance_is_refused_at_the_line_using_it() -> None:
    data = copy.deepcopy(CASE)
    data["linecodes"][0].update(r_matrix_ohm_per_km=_ZERO_4X4, x_matrix_ohm_per_km=_ZERO_4X4)
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    assert (caught.value.table, caught.value.row, caught.value.key) == ("lines", "lvline", "linecode")


# --- conductors of a geometry at one place (a division by zero, exit 70) ------------------------

_GEOMETRY = {
    "wires": [{"id": "w", "gmr_m": 0.005, "radius_m": 0.008, "rac_ohm_per_km": 0.3}],
    "line_geometries": [{"id": "g", "wires": ["w"] * 4, "x_m": [-1.0, 0.0, 1.0, 0.0], "h_m": [8.0, 8.0, 8.0, 7.0]}],
}


@pytest.mark.parametrize(("i", "j"), [(1, 2), (2, 4), (1, 4), (3, 4)])
def test_two_conductors_of_a_geometry_at_one_place_are_named(tmp_path: Path, i: int, j: int) -> None:
    data = copy.deepcopy(CASE) | copy.deepcopy(_GEOMETRY)
    line = data["lines"][1]
    line.pop("linecode")
    line["geometry"] = "g"
    circuit_from_data(data, "case.yaml")  # the geometry as given solves
    g = data["line_geometries"][0]
    g["x_m"][j - 1], g["h_m"][j - 1] = g["x_m"][i - 1], g["h_m"][i - 1]
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    assert (caught.value.table, caught.value.row, caught.value.key) == ("line_geometries", "g", "x_m")
    assert caught.value.message.startswith(f"conductors {i} and {j} are at the same place")
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(data))
    assert _solve_exit(path)[0] == 2


# --- a source's key of the other kind (a slack's p_kw was silently unused) ----------------------

_SLACK_ONLY = {"v_pu": 1.0, "angle_deg": 0.0, "mvasc3_mva": 100, "mvasc1_mva": 100, "x1_r1": 4, "x0_r0": 3,
               "isc3_a": 1000, "isc1_a": 1000, "r1_ohm": 0.1, "x1_ohm": 0.3, "r0_ohm": 0.1, "x0_ohm": 0.3,
               "r2_ohm": 0.1, "x2_ohm": 0.3}  # fmt: skip
_PQ_ONLY = {"conn": "wye", "p_kw": 3, "q_kvar": 1, "model": "constant", "vminpu": 0.9, "vmaxpu": 1.1}


@pytest.mark.parametrize(
    ("kind", "key", "value"),
    [("slack", k, v) for k, v in _PQ_ONLY.items()] + [("pq", k, v) for k, v in _SLACK_ONLY.items()],
)
def test_a_source_key_of_the_other_kind_is_refused(kind: str, key: str, value: Any) -> None:
    data = copy.deepcopy(CASE)
    if kind == "pq":
        data["sources"].append({"id": "s", "bus": "lv2", "phases": "abcn", "kind": "pq", "v_kv": 0.4, "p_kw": 3})
    else:
        data["sources"][0]["id"] = "s"
    data["sources"][-1 if kind == "pq" else 0][key] = value
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    assert (caught.value.table, caught.value.row, caught.value.key) == ("sources", "s", key)
    assert f"not a {kind}'s" in caught.value.message


def test_a_regulator_s_tap_range_upside_down_is_refused() -> None:
    data = copy.deepcopy(CASE)
    data["regulators"][0].update(min_tap_pu=1.1, max_tap_pu=0.9)
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    assert (caught.value.table, caught.value.row, caught.value.key) == ("regulators", "reg", "min_tap_pu")


# --- OpenDSS scripts: a connection OpenDSS checks only when it builds the circuit ---------------

SCRIPT = """clear
new circuit.t basekV=12.47 phases=3 bus1=src
new linecode.lc nphases=3 r1=0.1 x1=0.3 r0=0.3 x0=0.9 units=km
new line.l1 bus1=src bus2=b2 linecode=lc length=1 units=km
new transformer.t1 phases=3 windings=2 buses=[b2 b3] conns=[delta wye] kvs=[12.47 0.4] kvas=[500 500] xhl=4
new load.ld1 bus1=b3.1 phases=1 kV=0.23 kW=50 kvar=10
new regcontrol.r1 transformer=t1 winding=2 vreg=120 ptratio=2
solve
"""


@pytest.mark.parametrize(
    ("old", "new", "line", "table", "row", "key", "says"),
    [
        ("windings=2 buses=[b2 b3]", "windings=3 buses=[b2 b3]", 5, "Transformer", "t1", "Bus", "winding 3"),
        ("buses=[b2 b3] ", "buses=[b2] ", 5, "Transformer", "t1", "Bus", "winding 2"),
        ("windings=2 buses=[b2 b3] ", "", 5, "Transformer", "t1", "Bus", "winding 1"),
        ("transformer=t1 winding=2", "transformer=t9 winding=2", 7, "RegControl", "r1", "Transformer", "t9"),
        ("transformer=t1 winding=2", "winding=2", 7, "RegControl", "r1", "Transformer", "transformer"),
        ("winding=2 vreg", "winding=3 vreg", 7, "RegControl", "r1", "Winding", "windings 1-2"),
        ("winding=2 vreg", "winding=0 vreg", 7, "RegControl", "r1", "Winding", "windings 1-2"),
        ("winding=2 vreg", "winding=2 tapwinding=4 vreg", 7, "RegControl", "r1", "TapWinding", "windings 1-2"),
    ],
)
def test_a_script_s_broken_connection_names_the_object_s_line(
    tmp_path: Path, old: str, new: str, line: int, table: str, row: str, key: str, says: str
) -> None:
    path, output = _refused_edit(tmp_path, old, new)
    assert f"{path}:{line}: {table}[{row}].{key}: " in output and says in output


def test_the_base_script_solves(tmp_path: Path) -> None:
    path = tmp_path / "feeder.dss"
    path.write_text(SCRIPT)
    code, output = _solve_exit(path)
    assert code == 0, output


def test_a_script_without_a_circuit_is_named_once(tmp_path: Path) -> None:
    path = tmp_path / "empty.dss"
    path.write_text("clear\n! nothing here\n")
    code, output = _solve_exit(path)
    assert code == 2 and output.count(str(path)) == 1 and "defines no circuit" in output, output


# --- mgflow convert: a target that cannot be written is exit 6, naming it and what is in the way -


@pytest.mark.parametrize(
    ("target", "blocked_at", "reason"),
    [
        ("feeder.dss/case.yaml", "feeder.dss", "a file is there, not a folder"),
        ("feeder.dss/sub/case.yaml", "feeder.dss/sub", os.strerror(errno.ENOTDIR)),
    ],
)
def test_convert_to_a_place_a_file_blocks_is_exit_6_naming_it(
    tmp_path: Path, target: str, blocked_at: str, reason: str
) -> None:
    script = tmp_path / "feeder.dss"
    script.write_text(SCRIPT)
    run = CliRunner().invoke(main, ["convert", str(script), "--to", str(tmp_path / target)])
    assert run.exit_code == 6, run.output
    assert f"cannot write {tmp_path / target}: {tmp_path / blocked_at}: {reason}" in run.output
    assert "Traceback" not in run.output


@pytest.mark.parametrize(
    ("old", "new", "line", "element", "key"),
    [
        ("kvas=[500 500]", "kvas=[500 500", 5, "Transformer[t1]", "kVAs"),  # bracket left open
        ("kvs=[12.47 0.4]", 'kvs="12.47 0.4', 5, "Transformer[t1]", "kVs"),  # quote left open
        ("kvs=[12.47 0.4]", "kvs=(12.47 0.4", 5, "Transformer[t1]", "kVs"),
        ("r1=0.1 x1=0.3 r0", "r1=0.1 x1=0.3 rmatrix=[0.1 | 0.01 0.1 | 0.01 0.01 0.1 r0", 3, "LineCode[lc]", "RMatrix"),
    ],
)
def test_a_bracket_or_quote_left_open_is_said(
    tmp_path: Path, old: str, new: str, line: int, element: str, key: str
) -> None:
    path, output = _refused_edit(tmp_path, old, new)
    assert f"{path}:{line}: {element}.{key}: " in output and "a bracket or quote left open?" in output


@pytest.mark.parametrize(
    ("old", "new", "line", "element"),
    [
        ("phases=3 bus1=src", "phases=0 bus1=src", 2, "Vsource[source]"),
        ("linecode=lc length=1", "linecode=lc phases=-1 length=1", 4, "Line[l1]"),
        ("phases=3 windings=2", "phases=0 windings=2", 5, "Transformer[t1]"),
        ("bus1=b3.1 phases=1", "bus1=b3.1 phases=0", 6, "Load[ld1]"),
    ],
)
def test_an_element_of_no_phases_is_refused_at_its_line(
    tmp_path: Path, old: str, new: str, line: int, element: str
) -> None:
    path, output = _refused_edit(tmp_path, old, new)
    assert f"{path}:{line}: {element}.Phases: " in output and "at least one" in output


def test_a_case_whose_slack_was_turned_pq_says_it_needs_a_slack() -> None:
    data = copy.deepcopy(CASE)
    data["sources"][0].update(kind="pq", mvasc3_mva=100)  # the slack's keys stay: the kind is the mistake
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    assert (caught.value.table, caught.value.key) == ("sources", "kind")
    assert caught.value.message == "an unbalanced case needs a slack source or grid-forming units (dgs)"


_POSITIVE_HEAD = "clear\nnew circuit.c basekv=12.47 pu=1.0\n"


@pytest.mark.parametrize(
    ("lines", "cls", "name", "key"),
    [
        ("new line.l1 bus1=sourcebus bus2=b2 length=0\nnew load.ld bus1=b2 kv=12.47 kw=10\n", "Line", "l1", "Length"),
        ("new line.l1 bus1=sourcebus bus2=b2 length=-1\nnew load.ld bus1=b2 kv=12.47 kw=10\n", "Line", "l1", "Length"),
        ("new line.l1 bus1=sourcebus bus2=b2\nnew load.ld bus1=b2 kv=0 kw=10\n", "Load", "ld", "kV"),
        ("new line.l1 bus1=sourcebus bus2=b2\nnew load.ld bus1=b2 kv=-0.23 kw=10\n", "Load", "ld", "kV"),
        ("new line.l1 bus1=sourcebus bus2=b2\nnew generator.g bus1=b2 kv=0 kw=10\n", "Generator", "g", "kV"),
        ("new transformer.t buses=[sourcebus b2] kvs=[12.47 0] kvas=[500 500]\n", "Transformer", "t", "kV"),
        ("new transformer.t buses=[sourcebus b2] kvs=[12.47 0.48] kvas=[500 -5]\n", "Transformer", "t", "kVA"),
        ("new capacitor.c1 bus1=sourcebus kvar=100 kv=0\n", "Capacitor", "c1", "kV"),
        ("new reactor.r1 bus1=sourcebus kvar=100 kv=-1\n", "Reactor", "r1", "kV"),
    ],
)
def test_a_zero_or_negative_rating_or_length_is_named(
    lines: str, cls: str, name: str, key: str, tmp_path: Path
) -> None:
    """A kV, kVA or length the element's law divides by or scales with, at zero or below, is a
    CaseError naming the object's line, class, name and property (exit 2): OpenDSS reads it,
    and the phase network met a division by zero, a singular line or a negative impedance."""
    path = tmp_path / "rating.dss"
    path.write_text(_POSITIVE_HEAD + lines + "solve\n")
    line_no = next(k for k, text in enumerate(path.read_text().splitlines(), 1) if f".{name} " in text)
    with pytest.raises(CaseError) as caught:
        solve_dss(read_dss(path))
    error = caught.value
    assert (error.file, error.table, error.row, error.key) == (f"{path}:{line_no}", cls, name, key)
    assert "must be positive" in str(error)


def test_a_basekv_of_zero_is_named(tmp_path: Path) -> None:
    path = tmp_path / "base.dss"
    path.write_text("clear\nnew circuit.c basekv=0 pu=1.0\nnew load.ld bus1=sourcebus kv=12.47 kw=10\nsolve\n")
    with pytest.raises(CaseError) as caught:
        solve_dss(read_dss(path))
    assert (caught.value.table, caught.value.key) == ("Vsource", "BasekV")


@pytest.mark.parametrize(
    "placed",
    [
        "new linegeometry.g nconds=3 nphases=3 cond=1 wire=w x=0 h=9 cond=2 wire=w x=0 h=9 cond=3 wire=w x=1 h=9\n"
        "new line.l1 bus1=sourcebus bus2=b2 geometry=g length=1 units=km\n",
        "new linespacing.s nconds=3 nphases=3 x=[0 1 1] h=[9 9 9] units=m\n"
        "new line.l1 bus1=sourcebus bus2=b2 spacing=s wires=[w w w] length=1 units=km\n",
    ],
)
def test_two_conductors_of_a_script_s_geometry_at_one_place_are_named(placed: str, tmp_path: Path) -> None:
    path = tmp_path / "placed.dss"
    wire = "new wiredata.w gmr=0.01 radius=0.02 rac=0.3 runits=km gmrunits=m radunits=m\n"
    path.write_text(_POSITIVE_HEAD + wire + placed + "new load.ld bus1=b2 kv=12.47 kw=10\nsolve\n")
    with pytest.raises(CaseError) as caught:
        solve_dss(read_dss(path))
    assert (caught.value.table, caught.value.row) == ("Line", "l1")
    assert "are at the same place" in str(caught.value)
