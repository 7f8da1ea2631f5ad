"""User input never ends in a traceback: an integer option in any script, a comma list
with an empty name, a load that draws nothing (scan), an event that opens a node's only
path to ground (simulate), a JSON result nested too deeply (check). Each is a typed error
with exit 2 naming what is wrong, or an answer that is right."""

from __future__ import annotations

import re

import click
import numpy as np
import pytest
from click.testing import CliRunner
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.cli import _names, main
from mgflow.errors import CaseError
from mgflow.periodic.run import start_cycles
from mgflow.scan.run import scan

PSS_3DG = CASES / "pss_3dg.yaml"
LAB = CASES / "lab_3dg.yaml"


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def no_traceback(result) -> None:
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception


# --init cycles:N: N in ASCII digits only; str.isdigit takes '²' and int() takes '٣'
inits = st.one_of(
    st.text(max_size=12),
    st.builds(lambda tail: "cycles:" + tail, st.text(max_size=8)),
    st.builds(lambda n: f"cycles:{n}", st.integers(-5, 10**6)),
    st.sampled_from(["pf", "flat", "cycles:²", "cycles:٣", "cycles:１", "cycles: 3", "cycles:3 ", "cycles:+3"]),
)


@settings(max_examples=300, deadline=None)
@given(inits)
def test_init_is_pf_flat_or_ascii_cycles(init):
    expected = re.fullmatch(r"cycles:([0-9]+)", init, flags=re.ASCII)
    try:
        got = start_cycles(init)
    except CaseError as error:
        assert "--init" in str(error)
        assert init not in ("pf", "flat")
        assert expected is None or not 1 <= int(expected[1]) <= 20_000
        return
    if init == "pf":
        assert got is None
    elif init == "flat":
        assert got == 0
    else:
        assert expected is not None and got == int(expected[1]) and 1 <= got <= 20_000


@pytest.mark.parametrize("init", ["cycles:²", "cycles:٣", "cycles:", "cycles:-1", "cycle:3"])
def test_a_bad_init_exits_2(init):
    result = invoke("pss", PSS_3DG, "--init", init)
    assert result.exit_code == 2 and "--init" in result.output, result.output


names_text = st.text(alphabet=st.sampled_from(list("AB1 ,;\t.")), max_size=12)


@settings(max_examples=300, deadline=None)
@given(names_text)
def test_a_comma_list_has_no_empty_name(text):
    empty = re.search(r"(^|,)\s*(,|$)", text) is not None  # a name of nothing but blanks
    try:
        items = _names(text, "--bus")
    except click.BadParameter as error:
        assert empty and error.param_hint == "--bus"
        return
    assert not empty
    assert items == tuple(run.strip() for run in re.findall(r"[^,]+", text))


@pytest.mark.parametrize(
    "args",
    [
        ("scan", PSS_3DG, "--bus", ","),
        ("scan", PSS_3DG, "--bus", "B1,,B2"),
        ("scan", PSS_3DG, "--bus", "B1,"),
        ("scan", PSS_3DG, "--transfer", ","),
        ("sweep", LAB, "--all-loads", "--lambda", "0:1:0.5", "--to-limit", "--pv-buses", ","),
        ("sweep", LAB, "--load", ", ,", "--lambda", "0:1:0.5"),
    ],
)
def test_an_empty_name_in_a_list_option_exits_2(args):
    result = invoke(*args)
    no_traceback(result)
    assert result.exit_code == 2, result.output
    option = next(a for a in args if str(a).startswith("--") and a not in ("--all-loads", "--lambda", "--to-limit"))
    assert option in result.output


@settings(max_examples=15, deadline=None)
@given(st.sampled_from([";", "|", " ", "/", "\t", ":", ".", "  "]))
def test_buses_joined_by_another_separator_are_named_unknown(separator):
    result = invoke("scan", PSS_3DG, "--points", 3, "--bus", f"B1{separator}B2")
    no_traceback(result)
    assert result.exit_code == 2 and "--bus: no node" in result.output, result.output


def _without(text: str, line: str) -> str:
    assert line in text
    return text.replace(line, "")


@pytest.mark.parametrize("law", ["impedance", "admittance"])
def test_a_load_that_draws_nothing_is_an_open_circuit(tmp_path, law):
    """LD2 at 0 kW, 0 kvar draws no current at any voltage: the scan is the scan of the
    case without LD2 (the power flow is the same: it draws nothing there either)."""
    text = PSS_3DG.read_text(encoding="utf-8")
    line = "  - {id: LD2, bus: B2, p_kw: 8, q_kvar: 3}\n"
    (tmp_path / "zero.yaml").write_text(text.replace("p_kw: 8, q_kvar: 3", "p_kw: 0, q_kvar: 0"))
    (tmp_path / "gone.yaml").write_text(_without(text, line))
    zero, gone = (mgflow.load_case(tmp_path / name) for name in ("zero.yaml", "gone.yaml"))
    a, b = (scan(case, points=60, power_loads=law) for case in (zero, gone))
    assert np.all(np.isfinite(a.z_ohm))
    np.testing.assert_allclose(a.z_ohm, b.z_ohm, rtol=1e-9, atol=0)


def test_a_zero_load_scans_on_the_command_line(tmp_path):
    path = tmp_path / "zero.yaml"
    path.write_text(PSS_3DG.read_text(encoding="utf-8").replace("p_kw: 8, q_kvar: 3", "p_kw: 0, q_kvar: 0"))
    result = invoke("scan", path, "--points", 40)
    no_traceback(result)
    assert result.exit_code == 0, result.output


def test_an_event_that_opens_a_nodes_only_path_to_ground_exits_2_before_integrating(tmp_path, monkeypatch):
    """PCC1 of lab_3dg: R1, the unit's feeder and the line L12; R1 scaled to 0 leaves two
    inductors in series, a node the averaged model built with R1 cannot carry. Refused
    before the 5 s up to the event are integrated."""
    from mgflow.dynamics import simulate

    def refuse(*args, **kwargs):
        raise AssertionError("integrated before refusing")

    monkeypatch.setattr(simulate, "_integrator", refuse)
    events = tmp_path / "events.yaml"
    events.write_text("events:\n  - {t_s: 5, load: R1, scale: 0}\n")
    result = invoke("simulate", LAB, "--t-end", 10, "--events", events)
    no_traceback(result)
    assert result.exit_code == 2, result.output
    assert str(events) in result.output and "load R1 -> scale 0" in result.output and "PCC1" in result.output


def test_a_load_scaled_to_zero_beside_other_elements_simulates(tmp_path):
    """V2 at PCC2 scaled to 0 (a power load, which the model carries behind its own
    dynamics): a legitimate open load, simulated through the event."""
    events = tmp_path / "events.yaml"
    events.write_text("events:\n  - {t_s: 0.01, load: V2, scale: 0}\n")
    result = invoke("simulate", LAB, "--t-end", 0.05, "--events", events, "--json")
    no_traceback(result)
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize("opening", ["[", '{"a":'])
def test_check_on_json_nested_too_deeply_exits_2(tmp_path, opening):
    path = tmp_path / "deep.json"
    closing = "]" if opening == "[" else "}"
    path.write_text(opening * 100_000 + ("" if opening == "[" else "1") + closing * 100_000)
    result = invoke("check", path, LAB)
    no_traceback(result)
    assert result.exit_code == 2 and str(path) in result.output and "nested too deeply" in result.output


def test_an_out_directory_whose_manifest_is_nested_too_deeply_is_refused_not_a_traceback(tmp_path):
    """Every JSON mgflow reads meets the decoder's depth: the result file (above) and the
    manifest of an --out directory, which is then one mgflow cannot read."""
    from click.testing import CliRunner

    from mgflow.cli import main
    from mgflow.report.output import MANIFEST

    out = tmp_path / "run"
    out.mkdir()
    (out / MANIFEST).write_text("[" * 100_000 + "]" * 100_000)
    (out / "notes.txt").write_text("the user's")
    result = CliRunner().invoke(main, ["solve", str(CASES / "lab_3dg.yaml"), "--out", str(out)])
    assert result.exit_code == 2, result.output  # a file of no run mgflow can read: not its to replace
    assert "internal error" not in result.output and "Traceback" not in result.output
    assert (out / "notes.txt").read_text() == "the user's"
    assert (out / MANIFEST).read_text().startswith("[[[")  # nothing replaced
