"""A cell array of texts, one a line (a MATPOWER case's bus names, generator types and
fuels), read in one pass (``matlab._string_cells``) against the tokenizer and the
expression parser reading it: the same fields, and the same refusal where either refuses."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.case import matlab
from mgflow.errors import CaseError

LINES = st.one_of(
    st.text(alphabet="ab 1'%.;", max_size=6).map(lambda t: "\t'" + t.replace("'", "''") + "';"),
    st.sampled_from(["", "  ", "'x'", "'a' 'b';", "'a', 'b';", "'it''s'", "3;", "'a'};", "'unterminated;", "% note"]),
)


def _evaluate(text: str, whole: bool) -> Any:
    with pytest.MonkeyPatch.context() as patch:
        if not whole:
            patch.setattr(matlab, "_string_cells", lambda lines, first: None)
        try:
            return matlab.evaluate(text, "c.m").fields
        except CaseError as error:
            return ("refused", error.message, error.table, error.row)


@settings(max_examples=300, deadline=None)
@given(lines=st.lists(LINES, max_size=6), closing=st.sampled_from(["};", "}", " } ; "]))
def test_texts_read_in_one_pass_are_the_texts_parsed(lines, closing):
    text = "function mpc = c\nmpc.version = '2';\nmpc.bus_name = {\n" + "\n".join(lines) + f"\n{closing}\n"
    assert _evaluate(text, True) == _evaluate(text, False)


def test_a_matpower_name_table_is_read_in_one_pass(monkeypatch):
    parsed: list[str] = []
    cell_literal = matlab._Interpreter.cell_literal
    monkeypatch.setattr(
        matlab._Interpreter, "cell_literal", lambda self, line: parsed.append("cell") or cell_literal(self, line)
    )
    fields = matlab.evaluate("mpc.bus_name = {\n\t'AUBURN 1';\n\t'O''NEIL';\n};\n", "c.m").fields
    assert fields["bus_name"] == ["AUBURN 1", "O'NEIL"]
    assert parsed == []
