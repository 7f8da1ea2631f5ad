"""``mgflow pss`` on a case whose units have no switched converter: it says that nothing
switches and reports no carrier (the integration's grid is not a carrier)."""

from __future__ import annotations

import json

from click.testing import CliRunner
from conftest import CASES

from mgflow.cli import main

LAB = str(CASES / "lab_3dg.yaml")  # three droop units, no converter key


def test_pss_without_a_converter_reports_no_carrier_in_text_and_json() -> None:
    text = CliRunner().invoke(main, ["pss", LAB])
    assert text.exit_code == 0, text.output
    assert "no unit switches (averaged bridges only): no carrier" in text.output
    assert "m_f =" not in text.output
    as_json = CliRunner().invoke(main, ["pss", LAB, "--json"])
    assert as_json.exit_code == 0, as_json.output
    report = json.loads(as_json.stdout)
    assert report["m_f"] is None and report["switched"] is False


def test_a_switched_case_still_reports_its_carrier() -> None:
    result = CliRunner().invoke(main, ["pss", str(CASES / "pss_3dg.yaml"), "--json"])
    assert result.exit_code == 5, result.output  # pss_3dg's orbit is unstable at m_f = 21
    report = json.loads(result.stdout)
    assert report["m_f"] == 21 and report["switched"] is True
