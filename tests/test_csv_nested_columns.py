"""A CSV table's nested columns (``filter.r_ohm``, ``p_kw.a``) beside the whole they belong to."""

from __future__ import annotations

from pathlib import Path

import pytest

from mgflow.case.reader import read_csv_table
from mgflow.errors import CaseError


@pytest.mark.parametrize(
    ("header", "row"),
    [
        ("id,bus,p_kw,p_kw.a", "L1,b1,30,10"),
        ("id,bus,p_kw.a,p_kw", "L1,b1,10,30"),
        ("id,bus,filter,filter.r_ohm", "D1,b1,x,0.1"),
        ("id,bus,filter.r_ohm,filter", "D1,b1,0.1,x"),
        ("id,bus,a,a.b.c", "X,b1,1,2"),
        ("id,bus,a.b.c,a.b", "X,b1,2,1"),
    ],
)
def test_a_row_filling_a_whole_and_its_part_names_both_columns(header: str, row: str, tmp_path: Path) -> None:
    """Each row may fill the whole or its parts (a converted table edited by hand holds both
    columns); one filling both is a CaseError naming the file's line and the columns, never
    a TypeError (exit 70)."""
    path = tmp_path / "t.csv"
    path.write_text(f"{header}\n{row}\n")
    with pytest.raises(CaseError) as caught:
        read_csv_table(path, "loads", "case.yaml")
    message = str(caught.value)
    assert f"{path} line 2" in message and "both fill" in message
    whole, part = sorted(header.split(",")[2:], key=len)
    assert whole in message and (part in message or f"{whole}.*" in message)


def test_rows_filling_the_whole_or_the_parts_read_as_written(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_text("id,bus,p_kw,p_kw.a,p_kw.b\nL1,b1,30,,\nL2,b1,,10,20\n")
    rows = read_csv_table(path, "loads", "case.yaml")
    assert rows == [{"id": "L1", "bus": "b1", "p_kw": "30"}, {"id": "L2", "bus": "b1", "p_kw": {"a": "10", "b": "20"}}]
