"""The first hour of a new user: every command's text output on every shipped case ends in
one of its documented exit codes, never a traceback; an unexpected exception is a bug said
as one (exit 70); nothing depends on a fixed port."""

from __future__ import annotations

import contextlib
import socket
import warnings

import pytest
from click.testing import CliRunner
from conftest import CASES

from mgflow.cli import EXIT_INTERNAL, main
from mgflow.report.output import MANIFEST

SMALL = ["lab_3dg.yaml", "hierarchical_12bus.yaml", "droop_12bus.yaml", "grid_feeder.yaml", "case14.m"]
SWITCHED = ["pss_3dg.yaml", "resonance_3dg.yaml"]

# command, its arguments after CASE, the cases it runs on, the exit codes its --help documents
COMMANDS = [
    ("solve", [], SMALL + SWITCHED, {0, 1, 2}),
    ("opf", [], SMALL, {0, 2, 3}),
    ("sweep", ["--all-loads", "--lambda", "0:0.2:0.1"], SMALL, {0, 1, 2}),
    ("modes", ["--count", "3"], SMALL, {0, 1, 2, 5}),
    ("simulate", ["--t-end", "0.02"], SMALL, {0, 1, 2}),
    ("scan", ["--points", "40"], SMALL + SWITCHED, {0, 1, 2}),
    ("pss", ["--floquet", "2"], ["pss_3dg.yaml"], {0, 1, 2, 5}),
]


def _clean(result, codes):
    assert result.exit_code != EXIT_INTERNAL, result.output
    assert "Traceback" not in result.output, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    assert result.exit_code in codes, result.output
    assert result.output.strip(), "a command that prints nothing"


@pytest.mark.parametrize(
    ("command", "extra", "case", "codes"),
    [
        pytest.param(command, extra, case, codes, id=f"{command}-{case}")
        for command, extra, cases, codes in COMMANDS
        for case in cases
    ],
)
def test_text_output_of_every_command_on_every_shipped_case(command, extra, case, codes):
    result = CliRunner().invoke(main, [command, str(CASES / case), *extra])
    _clean(result, codes)


def test_opf_text_out_and_write_case_then_check(tmp_path):
    """The README's EOPF example with every output, then mgflow check on what it wrote."""
    out, written = tmp_path / "r", tmp_path / "optimal.yaml"
    case = str(CASES / "lab_3dg.yaml")
    result = CliRunner().invoke(main, ["opf", case, "--out", str(out), "--write-case", str(written)])
    _clean(result, {0})
    assert "rightmost mode" in result.output and "the case's own settings" in result.output
    assert (out / MANIFEST).exists()
    _clean(CliRunner().invoke(main, ["check", str(out / "result.json"), case]), {0})
    _clean(CliRunner().invoke(main, ["solve", str(written)]), {0})
    again = CliRunner().invoke(main, ["opf", case, "--out", str(out), "--write-case", str(written)])
    _clean(again, {0})  # a second run into its own earlier output is not refused


def test_text_output_of_batch_and_validate(tmp_path):
    case = str(CASES / "lab_3dg.yaml")
    scenarios = str(CASES / "profiles" / "lab_day.csv")
    _clean(CliRunner().invoke(main, ["batch", case, "--scenarios", scenarios, "--out", str(tmp_path / "b.csv")]), {0})
    _clean(CliRunner().invoke(main, ["validate", case]), {0})


def test_an_unexpected_exception_is_one_block_with_exit_70(monkeypatch):
    import mgflow.pf.solve

    def broken(*args, **kwargs):
        raise RuntimeError("a planted bug")

    monkeypatch.setattr(mgflow.pf.solve, "solve", broken)
    monkeypatch.delenv("MGFLOW_DEBUG", raising=False)
    result = CliRunner().invoke(main, ["solve", str(CASES / "lab_3dg.yaml")])
    assert result.exit_code == EXIT_INTERNAL == 70
    assert "Traceback" not in result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith("internal error: RuntimeError: a planted bug at test_front_page.py")
    monkeypatch.setenv("MGFLOW_DEBUG", "1")
    debug = CliRunner().invoke(main, ["solve", str(CASES / "lab_3dg.yaml")])
    assert isinstance(debug.exception, RuntimeError)


def test_a_usage_error_raised_inside_a_command_keeps_clicks_exit_2():
    result = CliRunner().invoke(main, ["sweep", str(CASES / "lab_3dg.yaml"), "--lambda", "0:1:0.5"])
    assert result.exit_code == 2 and "--all-loads" in result.output and "internal error" not in result.output


def test_a_local_dask_cluster_does_not_need_the_dashboard_port():
    """Port 8787 (Dask's default dashboard) held by someone else: no warning, no error."""
    distributed = pytest.importorskip("distributed")
    from conftest import local_cluster

    holder = socket.socket()
    with contextlib.suppress(OSError):  # already taken on this machine: the condition holds anyway
        holder.bind(("127.0.0.1", 8787))
        holder.listen()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with local_cluster(n_workers=1) as cluster, distributed.Client(cluster) as client:
                assert client.submit(sum, [1, 2]).result() == 3
    finally:
        holder.close()
