"""The reading of a case's tables whole (``reader._rows_as_written``, taken when every row is
already as the schema reads it: MATPOWER's) against the reading row by row and key by key,
which stays in the code for every other table: the same rows, key order and types, and for
a table one of them refuses the same first error (file, table, row, key, message) with the
same others attached."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.case import reader
from mgflow.errors import CaseError

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-16, 1e15, 2e15, -1.0, 1.0, 0.5]),
    st.integers(-3, 3),
    st.booleans(),
    st.none(),
    st.sampled_from(["1.5", "x"]),
)
TEXT = st.one_of(
    st.sampled_from(["B1", "B2", "B.3", " ", "", "pv", "slack", "pq", "nope"]),
    st.integers(1, 3),
    st.none(),
)
ROW = st.fixed_dictionaries(
    {},
    optional={
        "id": TEXT,
        "bus": TEXT,
        "kind": TEXT,
        "p_kw": NUMBERS,
        "q_kvar": NUMBERS,
        "v_pu": NUMBERS,
        "r_pu": NUMBERS,
        "x_pu": NUMBERS,
        "typo_kw": NUMBERS,
    },
)
TABLES = ("buses", "lines", "loads", "sources")


def _read(data: dict[str, Any], whole: bool) -> Any:
    with pytest.MonkeyPatch.context() as patch:
        if not whole:
            patch.setattr(reader, "_rows_as_written", lambda rows, table: None)
        try:
            return reader.coerce_case(data, "case.yaml")
        except CaseError as error:
            return [(e.message, e.file, e.table, e.row, e.key) for e in (error, *error.also)]


def _shape(value: Any) -> Any:
    """The value with each float's type and bits, so that 1 and 1.0, 0.0 and -0.0 differ."""
    if isinstance(value, dict):
        return [(k, _shape(v)) for k, v in value.items()]
    if isinstance(value, list):
        return [_shape(v) for v in value]
    if isinstance(value, float):
        return ("float", math.copysign(1.0, value), repr(value))
    return (type(value).__name__, value)


@settings(max_examples=300, deadline=None)
@given(table=st.sampled_from(TABLES), rows=st.lists(ROW, max_size=6))
def test_a_table_read_whole_is_the_table_read_row_by_row(table, rows):
    data = {"mgflow": 1, "name": "t", "base": {"s_kva": 100.0, "f_hz": 50.0}, table: rows}
    assert _shape(_read(data, True)) == _shape(_read(data, False))


def test_a_matpower_shaped_table_is_read_whole(monkeypatch):
    """The claim the speed rests on: rows of floats and text that pass are not read one by one."""
    rows = [{"id": f"B{k}", "v_start_pu": 1.0, "gs_kw": 2.5} for k in range(3)]
    calls: list[str] = []
    group = reader._coerce_group
    monkeypatch.setattr(reader, "_coerce_group", lambda data, key, ctx: calls.append(key.name) or group(data, key, ctx))
    checked = reader.coerce_case({"mgflow": 1, "name": "t", "base": {"s_kva": 1.0}, "buses": rows}, "c")
    assert [row["id"] for row in checked["buses"]] == ["B0", "B1", "B2"]
    assert "buses" not in calls
