"""The fast paths of the case readers give what the exact paths give.

A MATPOWER matrix body is parsed by numpy in one pass (``matlab._matrix_at_once``) and only
where numpy cannot take it cell by cell (``matlab._matrix_cell_by_cell``, which says what is
wrong where): on any body the two agree to the bit, or the fast path declines. The row
checks of ``mgflow.case.matpower`` run as array operations: a number that cannot be read
is still refused naming its own table, row and column.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import event, given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.case import matlab, validate, yamlfile
from mgflow.errors import CaseError

CASE14 = (ROOT / "cases" / "case14.m").read_text()

# Cells as MATPOWER files write them, and cells that are not one number (an expression, a
# typo), with the separators a body may hold between them.
_NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**20), 10**20).map(str),
    st.sampled_from(["Inf", "-Inf", "+Inf", "NaN", "nan", "-0", "1.", ".5", "+3", "1e-320", "1E5", "2.5e+3", "0.1"]),
)
_NOT_ONE_NUMBER = st.sampled_from(
    ["1e", "Ina", "-", "1-2", "e5", "..5", "1.2.3", "+-1", "InfInf", "NaNa", "1e5e5", "."]
)
_BETWEEN = st.sampled_from([" ", "\t", ",", ", ", " ,", "  "])
_ROW_END = st.sampled_from([";", ";;", " ;", "; ", ""])


@st.composite
def _bodies(draw: st.DrawFn) -> list[tuple[int, str]]:
    """The lines of a matrix body: rows of cells, one or more rows a line; some bodies with
    a row of another width, some with a cell that is not a number."""
    width = draw(st.integers(1, 5))
    ragged, spoiled = draw(st.integers(0, 3)) == 0, draw(st.integers(0, 3)) == 0
    lines = []
    for number in range(1, draw(st.integers(1, 5)) + 1):
        rows = []
        for _ in range(draw(st.integers(0, 3))):
            size = width + (draw(st.sampled_from([-1, 1])) if ragged and draw(st.booleans()) else 0)
            cells = draw(st.lists(_NUMBERS, min_size=size, max_size=size))
            if spoiled and cells and draw(st.booleans()):
                cells[draw(st.integers(0, len(cells) - 1))] = draw(_NOT_ONE_NUMBER)
            rows.append("".join(cell + draw(_BETWEEN) for cell in cells) + draw(_ROW_END))
        lines.append((number, draw(st.sampled_from(["", "\t", " "])) + " ".join(rows)))
    return lines


def _exact(body: list[tuple[int, str]]) -> np.ndarray | str | None:
    try:
        return matlab._matrix_cell_by_cell(body, "bus")
    except matlab._RaggedRowError as exc:
        return str(exc)


@settings(max_examples=150, deadline=None)
@given(_bodies())
def test_a_matrix_body_parsed_at_once_is_the_cell_by_cell_parse_to_the_bit(body: list[tuple[int, str]]) -> None:
    fast = matlab._matrix_at_once(body)
    exact = _exact(body)
    event("taken" if fast is not None else "declined")
    if fast is None:
        return  # declined: the exact path decides (and names a ragged row's line)
    assert isinstance(exact, np.ndarray), (body, exact)
    assert fast.shape == exact.shape and fast.dtype == exact.dtype
    assert fast.tobytes() == exact.tobytes()


def test_numbers_the_fast_path_takes_are_the_cells_floats() -> None:
    """The forms MATPOWER's library writes, each against float() of its text."""
    cells = ["1", "-0", "0.1", "1e-320", "1.7976931348623157e308", "Inf", "-Inf", "NaN", "2.5E+3", ".5", "1."]
    fast = matlab._matrix_at_once([(1, " ".join(cells) + ";"), (2, ",".join(cells))])
    assert fast is not None and fast.shape == (2, len(cells))
    expected = np.array([[float(c) for c in cells]] * 2)
    assert fast.tobytes() == expected.tobytes()


def test_a_ragged_matrix_is_refused_with_its_line(tmp_path: Path) -> None:
    text = CASE14.replace("\t3\t2\t94.2\t19\t0\t0\t1\t1.01", "\t3\t2\t94.2\t19\t0\t0\t1", 1)
    line = next(k for k, row in enumerate(text.splitlines(), start=1) if row.startswith("\t3\t2\t94.2"))
    path = tmp_path / "case.m"
    path.write_text(text)
    with pytest.raises(CaseError, match=f"line {line}: row 3 has 12 columns, the first row 13") as info:
        mgflow.load_case(path)
    assert (info.value.table, info.value.row) == ("bus", "3")


def _rows_of(text: str, table: str) -> list[tuple[int, list[str]]]:
    """(line index, cells) of each row of ``mpc.<table> = [ ... ];`` in a case's text."""
    lines = text.splitlines()
    start = lines.index(f"mpc.{table} = [") + 1
    rows = []
    for k in range(start, len(lines)):
        if lines[k].startswith("]"):
            return rows
        rows.append((k, lines[k].strip().rstrip(";").split("\t")))
    raise AssertionError(table)


# (table, 0-based column, MATPOWER's column name) of every number a row is read for
_READ = [("bus", c, n) for c, n in ((1, "BUS_TYPE"), (2, "PD"), (3, "QD"), (4, "GS"), (5, "BS"), (7, "VM"))]
_READ += [("bus", 8, "VA"), ("bus", 9, "BASE_KV"), ("gen", 1, "PG"), ("gen", 2, "QG"), ("gen", 5, "VG")]
_READ += [("branch", c, n) for c, n in ((2, "BR_R"), (3, "BR_X"), (4, "BR_B"), (8, "TAP"), (9, "SHIFT"))]


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(_READ), st.integers(0, 19), st.sampled_from(["NaN", "Inf", "-Inf"]))
def test_a_number_that_is_not_finite_is_refused_by_its_table_row_and_column(
    tmp_path_factory: pytest.TempPathFactory, place: tuple[str, int, str], row: int, bad: str
) -> None:
    table, column, name = place
    lines = CASE14.splitlines()
    rows = _rows_of(CASE14, table)
    at, cells = rows[row % len(rows)]
    cells = [*cells]
    cells[column] = bad
    lines[at] = "\t" + "\t".join(cells) + ";"
    path = tmp_path_factory.mktemp("case") / "case.m"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(CaseError) as info:
        mgflow.load_case(path)
    refused = info.value
    assert (refused.table, refused.row, refused.key) == (table, str(row % len(rows) + 1), name), refused
    assert "finite number" in refused.message or "bus type" in refused.message


@settings(max_examples=40, deadline=None)
@given(st.sampled_from([("bus", 0, "BUS_I"), ("gen", 0, "GEN_BUS"), ("branch", 0, "F_BUS"), ("branch", 1, "T_BUS")]))
def test_a_bus_number_that_is_not_a_positive_whole_number_is_refused_by_its_row(
    tmp_path_factory: pytest.TempPathFactory, place: tuple[str, int, str]
) -> None:
    table, column, name = place
    rows = _rows_of(CASE14, table)
    for row, bad in ((0, "0"), (len(rows) - 1, "2.5"), (len(rows) // 2, "NaN"), (1, "-3")):
        lines = CASE14.splitlines()
        at, cells = rows[row]
        cells = [*cells]
        cells[column] = bad
        lines[at] = "\t" + "\t".join(cells) + ";"
        path = tmp_path_factory.mktemp("case") / "case.m"
        path.write_text("\n".join(lines) + "\n")
        with pytest.raises(CaseError, match="a bus number must be a positive whole number") as info:
            mgflow.load_case(path)
        assert (info.value.table, info.value.row, info.value.key) == (table, str(row + 1), name)


# --- YAML: libyaml under the strict rules reads what the pure reader reads -----------------

_YAML_TEXTS = [path.read_text() for path in sorted((ROOT / "cases").glob("*.yaml"))]
_YAML_SIGNS = st.sampled_from([*":-[]{}#'\"\t\n &*!|>%@`,?.0aZ\\", "\n  ", ": ", "- ", "!!float ", "&a ", "*a"])


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(_YAML_TEXTS), st.lists(st.tuples(st.floats(0, 1), st.integers(0, 3), _YAML_SIGNS), max_size=4))
def test_libyaml_reads_a_mutated_case_as_the_pure_reader_does(text: str, edits: list[tuple[float, int, str]]) -> None:
    """Characters that matter to YAML inserted, replacing or deleting some of a shipped case:
    whatever libyaml accepts, the pure reader accepts as the same data (every error is the
    pure reader's, as the fallback reads the text again)."""
    for where, drop, sign in edits:
        at = int(where * len(text))
        text = text[:at] + sign + text[at + drop :]
    read, fast = yamlfile._read_fast(text)
    event("libyaml read it" if read else "the pure reader decides")
    if read:
        assert repr(fast) == repr(yamlfile._read(yamlfile._StrictLoader, text))


def test_a_key_given_twice_is_refused_with_both_lines() -> None:
    with pytest.raises(CaseError, match=r"key 'p_kw' given twice \(line 4, first at line 2\)"):
        yamlfile.parse_yaml("loads:\n  - p_kw: 1\n    id: L1\n    p_kw: 2\n", "case.yaml")


# --- islands: scipy's connected components against a union-find written here -------------


def _islands_by_union_find(buses: list[str], lines: list[tuple[str, str]]) -> list[list[str]]:
    """The parts as a union-find gives them: each part in bus order, in the order of its first bus."""
    parent = {bus: bus for bus in buses}

    def root(bus: str) -> str:
        while parent[bus] != bus:
            bus = parent[bus]
        return bus

    for a, b in lines:
        if a in parent and b in parent:
            parent[root(a)] = root(b)
    parts: dict[str, list[str]] = {}
    for bus in parent:
        parts.setdefault(root(bus), []).append(bus)
    return list(parts.values())


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.sampled_from([f"B{k}" for k in range(12)]), max_size=14),
    st.lists(st.tuples(st.sampled_from([f"B{k}" for k in range(14)]), st.sampled_from([f"B{k}" for k in range(14)]))),
)
def test_the_islands_are_the_connected_parts_in_bus_order(buses: list[str], lines: list[tuple[str, str]]) -> None:
    """Ids given twice, lines to buses that do not exist, lines from a bus to itself: the
    parts as a union-find finds them, in the same order."""
    data = {"buses": [{"id": b} for b in buses], "lines": [{"from": a, "to": b} for a, b in lines]}
    assert validate.islands(data) == _islands_by_union_find(buses, lines)
