"""A value under an explicit YAML tag the tag cannot take (``!!float x``, ``!!map [1]``,
``!!timestamp 3``) is bad input named at its line, never an internal error: every standard
tag against scalars, sequences and mappings, at the top and inside a table's row."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.case.yamlfile import parse_yaml
from mgflow.errors import CaseError

TAGS = ("!!float", "!!int", "!!bool", "!!null", "!!str", "!!binary", "!!timestamp", "!!set", "!!map",
        "!!omap", "!!pairs", "!!seq", "!!merge", "!!value", "!!python/name:os.system")  # fmt: skip
VALUES = ("x", "1", "-.5", "[1]", "[a, b]", "{a: 1}", "{}", "''", "2020-13-40", "&&", "0x1g")


@settings(max_examples=150)
@given(st.sampled_from(TAGS), st.sampled_from(VALUES), st.booleans())
def test_a_tagged_value_is_read_or_named_at_its_line(tag: str, value: str, nested: bool) -> None:
    text = f"buses:\n  - {{id: B1, v_pu: {tag} {value}}}\n" if nested else f"mgflow: {tag} {value}\n"
    try:
        parse_yaml(text, "case.yaml")
    except CaseError as error:
        assert "line" in error.message, error.message


@pytest.mark.parametrize("text", ["mgflow: !!float x\n", "mgflow: !!set x\n", "mgflow: !!map [1]\n"])
def test_the_instances_reported_are_named(text: str) -> None:
    with pytest.raises(CaseError, match="line 1, column 9"):
        parse_yaml(text, "case.yaml")
