"""The format reference is derived from the schema and kept in step with it."""

from __future__ import annotations

from conftest import ROOT

from mgflow.case import schema
from mgflow.case.docs import reference


def test_committed_reference_equals_the_generated_one():
    committed = (ROOT / "docs" / "case-reference.md").read_text()
    assert committed == reference(), "run: python -m mgflow.case.docs > docs/case-reference.md"


def test_every_schema_key_is_documented():
    text = reference()

    def walk(key, path):
        for sub in key.keys:
            name = f"{path}{sub.name}"
            assert f"`{name}`" in text, name
            walk(sub, f"{name}[]." if sub.kind == schema.ROWS else f"{name}.")

    for top in schema.CASE.keys:
        walk(top, "")
