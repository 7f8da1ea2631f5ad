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


def test_the_readme_example_case_solves_as_described():
    import re

    import yaml

    import mgflow

    text = (ROOT / "README.md").read_text()
    block = re.search(r"```yaml\n(mgflow: 1\n.*?)```", text, re.S)
    assert block, "the README's example case"
    case = mgflow.Case.from_dict(yaml.safe_load(block.group(1)))
    result = mgflow.solve(case)
    assert result.frequency_hz == 50.0  # hierarchical: restored
    assert abs(result.buses["PCC1"]["v_pu"] - 1.0) < 1e-8  # the voltage-restoration bus
    # complete for the time domain too: its simulated steady state is that power flow
    from mgflow.dynamics.validate import validate

    assert validate(case, t_max_s=60.0).passed


def test_the_docs_point_to_nothing_outside_the_repository():
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        assert "case-format.md" not in path.read_text(), path


def test_the_readme_python_api_runs_as_written(monkeypatch):
    import re

    text = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(import mgflow\nfrom mgflow\.dynamics\.events.*?)```", text, re.S)
    assert block, "the README's Python API of the studies"
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(block.group(1), "README.md", "exec"), namespace)
    assert namespace["best"].status == "optimal"
    assert abs(namespace["study"].limit.lambda_max - 9.193) < 1e-3  # the figure the README quotes
    assert abs(namespace["day"].summary["efficiency_gain_pct"] - 3.82) < 5e-3
