"""Output paths and numeric options: checked before any work, written atomically, never
mixed with another run's files; nan, inf and sizes that would fill the memory refused."""

from __future__ import annotations

import errno
import json

import pytest
from click.testing import CliRunner
from conftest import CASES

from mgflow.cli import main
from mgflow.errors import EnvironmentFaultError
from mgflow.report import output
from mgflow.report.output import MANIFEST, OutputDir

LAB = str(CASES / "lab_3dg.yaml")
H12 = str(CASES / "hierarchical_12bus.yaml")


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize(
    "args",
    [
        ("solve", LAB, "--tol", "nan"),
        ("solve", LAB, "--tol", "inf"),
        ("solve", LAB, "--tol", "-1"),
        ("simulate", LAB, "--t-end", "nan"),
        ("simulate", LAB, "--t-end", "1", "--dt-out", "inf"),
        ("sweep", LAB, "--all-loads", "--lambda", "nan:1:0.1"),
        ("sweep", LAB, "--all-loads", "--lambda", "0:inf:1"),
        ("sweep", LAB, "--all-loads", "--lambda", "0:1:inf"),
        ("sweep", LAB, "--all-loads", "--lambda", "-2:1:0.5"),
        ("sweep", LAB, "--all-loads", "--lambda", "0:1:1e-9"),
        ("sweep", LAB, "--load", ",", "--lambda", "0:1:0.5"),
        ("simulate", LAB, "--t-end", "1e9"),
        ("simulate", LAB, "--t-end", "1", "--dt-out", "1e-12"),
        ("validate", LAB, "--t-max", "nan"),
    ],
)
def test_numbers_that_cannot_be_meant_are_refused_before_any_work(args):
    result = invoke(*args)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output


def test_a_sweep_size_cap_can_be_raised():
    refused = invoke("sweep", LAB, "--all-loads", "--lambda", "0:1:0.001", "--max-points", "100")
    assert refused.exit_code == 2 and "--max-points" in refused.output


def test_out_under_an_existing_file_is_refused_before_the_computation(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = invoke("solve", LAB, "--out", blocker / "run")
    assert result.exit_code == 2 and "is a file, not a directory" in result.output
    assert "converged" not in result.output  # nothing was computed


def test_an_unwritable_place_is_an_environment_fault():
    result = invoke("solve", LAB, "--out", "/proc/mgflow-cannot-be-here")
    assert result.exit_code == 6, result.output
    assert "cannot write there" in result.output


def test_a_foreign_directory_is_refused_and_force_writes_into_it(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    refused = invoke("solve", LAB, "--out", tmp_path)
    assert refused.exit_code == 2 and "--force" in refused.output
    forced = invoke("solve", LAB, "--out", tmp_path, "--force")
    assert forced.exit_code == 0
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert "result.json" in json.loads((tmp_path / MANIFEST).read_text())["files"]


def test_a_second_run_leaves_no_stale_file_of_the_first(tmp_path):
    first = invoke("solve", H12, "--out", tmp_path)  # writes dgs.csv (the case has units)
    assert first.exit_code == 0 and (tmp_path / "dgs.csv").exists()
    second = invoke("solve", CASES / "case14.m", "--out", tmp_path)  # no units: no dgs.csv
    assert second.exit_code == 0
    assert not (tmp_path / "dgs.csv").exists()
    listed = json.loads((tmp_path / MANIFEST).read_text())["files"]
    assert sorted(listed) == sorted(p.name for p in tmp_path.iterdir() if p.name != MANIFEST)


def test_a_full_disk_names_what_was_not_written_and_keeps_the_old_file(tmp_path, monkeypatch):
    out = OutputDir(tmp_path, "--out", "test")
    out.write_text("a.txt", "old")
    out.finish()
    again = OutputDir(tmp_path, "--out", "test")

    def full(handle):
        handle.write("new, half")
        raise OSError(errno.ENOSPC, "No space left on device")

    again.write("a.txt", full)
    again.write_text("b.txt", "b")
    with pytest.raises(EnvironmentFaultError, match=r"not written: a.txt \(No space left on device\); nothing else"):
        again.finish()
    assert (tmp_path / "a.txt").read_text() == "old"  # atomic: the old file, not half a new one
    assert not (tmp_path / "b.txt").exists()  # and the old run alone, not a mix of the two
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_the_summary_is_printed_before_files_fail(tmp_path, monkeypatch):
    real = output._written_temporary

    def failing(path, writer, mode="w"):
        if path.name == "buses.csv":
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, writer, mode)

    monkeypatch.setattr(output, "_written_temporary", failing)
    result = invoke("solve", LAB, "--out", tmp_path)
    assert result.exit_code == 6
    assert "converged in" in result.output and "not written: buses.csv" in result.output


def test_another_commands_files_stay_beside_a_new_run(tmp_path):
    # the README's path: a simulation's files and then the modes' plot in one folder
    simulated = invoke("simulate", LAB, "--t-end", "0.1", "--out", tmp_path, "--plot", tmp_path)
    assert simulated.exit_code == 0, simulated.output
    modes = invoke("modes", LAB, "--plot", tmp_path)
    assert modes.exit_code == 0, modes.output
    names = {p.name for p in tmp_path.iterdir()}
    assert {"timeseries.csv", "frequency.png", "eigenvalues.png"} <= names
    listed = json.loads((tmp_path / MANIFEST).read_text())["files"]
    assert listed["timeseries.csv"] == "simulate" and listed["eigenvalues.png"] == "modes"
