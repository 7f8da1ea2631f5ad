"""What --out/--plot write: mode bits from the umask, one run or the other after a failed
write (never a mix), every file under the manifest (checkpoints included), a tampered
manifest refused without removing anything, and the files of another case's run that a
new run replaces named."""

from __future__ import annotations

import errno
import gc
import json
import os
import stat
from pathlib import Path
from types import SimpleNamespace

import pytest
from click.testing import CliRunner
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.cli import main
from mgflow.errors import CaseError, EnvironmentFaultError
from mgflow.report import output
from mgflow.report.output import MANIFEST, OutputDir

LAB = CASES / "lab_3dg.yaml"
H12 = CASES / "hierarchical_12bus.yaml"


def invoke(*args: object):
    return CliRunner().invoke(main, [str(a) for a in args])


def snapshot(path: Path) -> dict[str, bytes]:
    """Every file under ``path`` (hidden ones too) with its bytes."""
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


class _Umask:
    def __init__(self, mask: int) -> None:
        self.mask = mask

    def __enter__(self) -> None:
        self.old = os.umask(self.mask)

    def __exit__(self, *exc: object) -> None:
        os.umask(self.old)


@settings(max_examples=30, deadline=None)
@given(mask=st.integers(0, 0o777))
def test_every_written_file_has_the_mode_the_umask_gives(tmp_path_factory, mask):
    path = tmp_path_factory.mktemp("modes")
    with _Umask(mask):
        out = OutputDir(path, "--out", "test")
        out.write_text("a.json", "{}")
        out.write("b.png", lambda h: h.write(b"\x89PNG"), "wb")
        out.checkpoint("c.json", "{}")
        out.finish()
    # what open() gives a new file: 0666 without the umask's bits
    expected = 0o666 & ~mask
    for name in ("a.json", "b.png", "c.json", MANIFEST):
        assert stat.S_IMODE((path / name).stat().st_mode) == expected, name


@pytest.mark.parametrize("mask", [0o022, 0o002])
def test_a_commands_files_follow_the_umask_like_the_batch_csv(tmp_path, mask):
    with _Umask(mask):
        result = invoke("solve", LAB, "--out", tmp_path / "run")
        (tmp_path / "plain").write_text("")  # what a plain open() gives, as the batch CSV is opened
    assert result.exit_code == 0, result.output
    plain = stat.S_IMODE((tmp_path / "plain").stat().st_mode)
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in (tmp_path / "run").iterdir()}
    assert modes and set(modes.values()) == {plain}, modes


def _failing_on(monkeypatch, name: str) -> None:
    real = output._written_temporary

    def failing(path, writer, mode="w"):
        if path.name == name:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, writer, mode)

    monkeypatch.setattr(output, "_written_temporary", failing)


@pytest.mark.parametrize("failing", ["result.json", "buses.csv", "dgs.csv"])
def test_a_failed_write_leaves_the_earlier_run_whole(tmp_path, monkeypatch, failing):
    first = invoke("solve", LAB, "--out", tmp_path)
    assert first.exit_code == 0, first.output
    before = snapshot(tmp_path)
    _failing_on(monkeypatch, failing)
    second = invoke("solve", H12, "--out", tmp_path)  # another case: every file would change
    assert second.exit_code == 6, second.output
    assert f"not written: {failing} (No space left on device)" in second.output
    assert snapshot(tmp_path) == before  # the old run, byte for byte, and no temporary left


def test_a_failed_manifest_leaves_the_earlier_run_whole(tmp_path, monkeypatch):
    first = invoke("solve", LAB, "--out", tmp_path)
    assert first.exit_code == 0
    before = snapshot(tmp_path)
    real = output.atomic_file

    def failing(path, mode="w"):
        if path.name == MANIFEST:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, mode)

    monkeypatch.setattr(output, "atomic_file", failing)
    second = invoke("solve", H12, "--out", tmp_path)
    assert second.exit_code == 6 and MANIFEST in second.output
    assert snapshot(tmp_path) == before


def test_a_killed_run_leaves_every_file_under_the_manifest(tmp_path):
    first = OutputDir(tmp_path, "--out", "pss")
    first.write_text("methods.json", "old")
    first.write_text("methods.csv", "old")
    first.finish()
    again = OutputDir(tmp_path, "--out", "pss")
    again.checkpoint("methods.json", "partial")
    again.write_text("methods.csv", "new")  # staged: a kill now never calls finish
    listed = json.loads((tmp_path / MANIFEST).read_text())["files"]
    visible = {p.name for p in tmp_path.iterdir() if not p.name.startswith(".")} - {MANIFEST}
    assert visible == set(listed) == {"methods.json"}  # the new run, partly: not beside the old csv
    OutputDir(tmp_path, "--out", "pss")  # and the next run is not refused


class _Killed(BaseException):
    """Stands for the SIGKILL of a run after its first method."""


def test_a_killed_compare_methods_leaves_its_methods_json_in_the_manifest(tmp_path, monkeypatch):
    from mgflow.periodic import compare

    def first_method_then_killed(*args, on_run, **kwargs):
        run = SimpleNamespace(method="nk", time_s=1.0, converged=True)
        on_run(SimpleNamespace(runs=[run], pending=("fd",), to_dict=lambda: {"runs": ["nk"], "pending": ["fd"]}))
        raise _Killed

    monkeypatch.setattr(compare, "compare_methods", first_method_then_killed)
    with pytest.raises(_Killed):
        CliRunner().invoke(main, ["pss", str(LAB), "--compare-methods", "--out", str(tmp_path)], catch_exceptions=False)
    listed = json.loads((tmp_path / MANIFEST).read_text())["files"]
    assert listed == {"methods.json": "pss"}
    assert json.loads((tmp_path / "methods.json").read_text())["pending"] == ["fd"]
    assert invoke("solve", LAB, "--out", tmp_path).exit_code == 0  # not refused


@pytest.mark.parametrize("entry", ["..", ".", "sub", "sub/x", "../outside.txt", "", "/etc/passwd"])
def test_a_manifest_naming_anything_but_a_file_here_is_refused_and_nothing_removed(tmp_path, entry):
    (tmp_path / "outside.txt").write_text("not mgflow's")
    run = tmp_path / "run"
    first = invoke("solve", LAB, "--out", run)
    assert first.exit_code == 0
    (run / "sub").mkdir()
    (run / "sub" / "x").write_text("kept")
    manifest = json.loads((run / MANIFEST).read_text())
    manifest["files"][entry] = "solve"  # a stale entry of this command: a run would remove it
    (run / MANIFEST).write_text(json.dumps(manifest))
    before = snapshot(tmp_path)
    for args in (("solve", H12, "--out", run), ("solve", H12, "--out", run, "--force")):
        refused = invoke(*args)
        assert refused.exit_code == 2, refused.output
        assert MANIFEST in refused.output and repr(entry) in refused.output
        assert "Traceback" not in refused.output
    assert snapshot(tmp_path) == before
    with pytest.raises(CaseError):
        OutputDir(run, "--out", "solve")


def test_files_of_another_cases_run_that_are_replaced_are_named(tmp_path):
    first = invoke("solve", H12, "--out", tmp_path)
    assert first.exit_code == 0
    again = invoke("solve", H12, "--out", tmp_path)
    assert "replaced" not in again.output  # the same case's run again: nothing to say
    other = invoke("solve", LAB, "--out", tmp_path)
    assert other.exit_code == 0, other.output
    line = next(text for text in other.output.splitlines() if text.startswith("replaced in"))
    for name in json.loads((tmp_path / MANIFEST).read_text())["files"]:
        assert f"{name} of mgflow solve {H12.resolve()}" in line
    cases = json.loads((tmp_path / MANIFEST).read_text())["cases"]
    assert set(cases.values()) == {str(LAB.resolve())}


def test_a_stale_file_removed_from_another_cases_run_is_named(tmp_path):
    first = invoke("solve", H12, "--out", tmp_path)  # writes dgs.csv
    assert first.exit_code == 0 and (tmp_path / "dgs.csv").exists()
    second = invoke("solve", CASES / "case14.m", "--out", tmp_path)  # no units: dgs.csv goes
    assert second.exit_code == 0 and not (tmp_path / "dgs.csv").exists()
    assert f"dgs.csv of mgflow solve {H12.resolve()}" in second.output


def test_a_full_disk_in_a_checkpoint_is_an_environment_fault(tmp_path, monkeypatch):
    real = output.atomic_file

    def failing(path, mode="w"):
        if path.name == "methods.json":
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, mode)

    monkeypatch.setattr(output, "atomic_file", failing)
    with pytest.raises(EnvironmentFaultError, match=r"methods\.json: not written: No space left"):
        OutputDir(tmp_path, "--out", "pss").checkpoint("methods.json", "{}")


def test_a_run_that_ends_before_its_finish_leaves_no_temporary(tmp_path):
    def run() -> None:
        out = OutputDir(tmp_path, "--out", "test")
        out.write_text("a.json", "{}")
        raise RuntimeError("the command failed after staging a file")

    with pytest.raises(RuntimeError):
        run()
    gc.collect()
    assert [p.name for p in tmp_path.iterdir()] == []
