"""Faults of the machine, not of the input: each is an EnvironmentFaultError (exit 6) that
says what happened, with the file system left as the fault found it or repaired: a compile
cache that cannot be made, a cut library (compiled again), parts of dead compiles (removed),
stdout on a full disk, a batch output that cannot take rows, a scheduler without workers,
a killed worker (the unfinished scenarios named, --resume finishes them)."""

from __future__ import annotations

import csv
import errno
import os
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import casadi as ca
import pytest
from click.testing import CliRunner
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow import cluster
from mgflow.cli import _with_stdout, main
from mgflow.errors import CaseError, EnvironmentFaultError
from mgflow.periodic import compiled
from mgflow.studies import batch
from mgflow.studies.batch import run_batch
from mgflow.studies.profile import read_profile

LAB = CASES / "lab_3dg.yaml"


def invoke(*args: object):
    return CliRunner().invoke(main, [str(a) for a in args])


def scenarios(path: Path, n: int) -> Path:
    path.write_text(
        "s,V2.p_kw,V2.q_kvar\n" + "".join(f"{k},{0.5 + 0.02 * k:.3f},{0.2 + 0.01 * k:.3f}\n" for k in range(n))
    )
    return path


def rows(path: Path) -> dict[str, dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as handle:
        return {row["scenario"]: row for row in csv.DictReader(handle)}


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> tuple[Path, dict[str, dict[str, str]]]:
    """20 scenarios of lab_3dg and their rows from one undisturbed run: the truth a disturbed
    and resumed run must give again."""
    folder = tmp_path_factory.mktemp("serial")
    source = scenarios(folder / "s.csv", 20)
    case = mgflow.load_case(LAB)
    run_batch(case, read_profile(source, case), folder / "serial.csv")
    return source, rows(folder / "serial.csv")


# ---- stdout --------------------------------------------------------------------------


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="/dev/full is Linux's")
@pytest.mark.parametrize("args", [("solve", LAB), ("solve", LAB, "--json"), ("solve", CASES / "case14.m", "--json")])
def test_stdout_on_a_full_disk_is_an_environment_fault(args):
    with open("/dev/full", "w") as full:
        done = subprocess.run(
            [sys.executable, "-m", "mgflow", *map(str, args)], stdout=full, stderr=subprocess.PIPE, text=True
        )
    assert done.returncode == 6, done.stderr
    assert "cannot write to stdout: No space left on device" in done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr


def test_an_oserror_not_of_stdout_stays_what_it_is():
    def command():
        raise OSError(errno.ENOSPC, "No space left on device")  # a write of a bug's own

    with pytest.raises(OSError):
        _with_stdout(command)


# ---- the compile cache ---------------------------------------------------------------


PROBE = """
import casadi as ca
x = ca.SX.sym("x", 3)
function = ca.Function("envio_probe", [x], [ca.sin(x) * ca.exp(x[0]) + x[2] ** 3])
"""
# a fresh process: one that loaded a library keeps it mapped under its path
COMPILE_AND_COMPARE = (
    PROBE
    + """
from mgflow.periodic import compiled
loaded, paths, ran = compiled.compile_functions([function])
point = ca.DM([0.3, -1.2, 0.7])
print(ran, float(ca.norm_inf(loaded["envio_probe"](point) - function(point))))
"""
)


def _function() -> ca.Function:
    scope: dict[str, ca.Function] = {}
    exec(PROBE, scope)
    return scope["function"]


def _in_a_new_process(cache: Path) -> str:
    env = {**os.environ, "MGFLOW_CACHE_DIR": str(cache)}
    return subprocess.run([sys.executable, "-c", COMPILE_AND_COMPARE], env=env, capture_output=True, text=True).stdout


@pytest.mark.parametrize("where", ["file", "proc"])
def test_a_cache_that_cannot_be_made_is_an_environment_fault(tmp_path, monkeypatch, where):
    if where == "file":
        blocker = tmp_path / "a-file"
        blocker.write_text("")
        monkeypatch.setenv("MGFLOW_CACHE_DIR", str(blocker))
    else:
        monkeypatch.setenv("MGFLOW_CACHE_DIR", "/proc/mgflow-cache")
    with pytest.raises(EnvironmentFaultError, match=r"compile cache .* cannot be made .* MGFLOW_CACHE_DIR"):
        compiled.compile_functions([_function()])


def test_pss_with_a_cache_under_a_file_exits_6(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("MGFLOW_CACHE_DIR", str(blocker))
    result = invoke("pss", CASES / "pss_3dg.yaml")
    assert result.exit_code == 6, result.output
    assert "MGFLOW_CACHE_DIR" in result.output and "Traceback" not in result.output


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> tuple[Path, bytes]:
    """A compiled library of the probe function, and its bytes."""
    cache = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MGFLOW_CACHE_DIR", str(cache))
        _, paths, _ = compiled.compile_functions([_function()])
    return paths["envio_probe"], paths["envio_probe"].read_bytes()


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_a_library_cut_anywhere_is_not_whole(tmp_path_factory, library, data):
    path, whole = library
    cut = tmp_path_factory.mktemp("cut") / path.name
    cut.write_bytes(whole[: data.draw(st.integers(0, len(whole) - 1))])
    assert not compiled._whole(cut)
    cut.write_bytes(whole)
    assert compiled._whole(cut)


@pytest.mark.parametrize("damage", ["empty", "cut", "not a library"])
def test_a_damaged_library_in_the_cache_is_compiled_again(tmp_path, library, damage):
    path, whole = library
    cache = tmp_path / "compiled"
    cache.mkdir()
    content = {"empty": b"", "cut": whole[: len(whole) // 2], "not a library": os.urandom(len(whole))}[damage]
    (cache / path.name).write_bytes(content)
    assert _in_a_new_process(tmp_path).split() == ["True", "0.0"]  # compiled again, the function's values
    assert (cache / path.name).read_bytes() == whole
    assert _in_a_new_process(tmp_path).split() == ["False", "0.0"]  # and loaded from the cache after


def test_parts_of_dead_compiles_are_removed_and_live_ones_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("MGFLOW_CACHE_DIR", str(tmp_path))
    ended = subprocess.Popen([sys.executable, "-c", "pass"])
    ended.wait()
    directory = compiled.cache_dir()
    directory.mkdir(parents=True)
    dead = directory / f"0123456789abcdef01234567.{ended.pid}.part"
    live = directory / f"0123456789abcdef01234567.{os.getpid()}.part"
    other = directory / "notes.part"
    for part in (dead, live, other):
        part.write_bytes(b"half")
    compiled.ready_cache()
    assert not dead.exists() and live.exists() and other.exists()


# ---- batch outputs -------------------------------------------------------------------


def test_batch_out_under_a_file_is_bad_input_and_in_proc_a_fault(tmp_path, serial):
    source, _ = serial
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    under = invoke("batch", LAB, "--scenarios", source, "--out", blocker / "out.csv")
    assert under.exit_code == 2 and "is a file, not a directory" in under.output  # as every --out
    proc = invoke("batch", LAB, "--scenarios", source, "--out", "/proc/mgflow.csv")
    assert proc.exit_code == 6 and "cannot write there" in proc.output
    assert blocker.read_text() == ""


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="/dev/full is Linux's")
@pytest.mark.parametrize("resume", [(), ("--resume",)])
def test_batch_out_on_a_device_is_refused_without_reading_it(serial, resume):
    source, _ = serial
    result = invoke("batch", LAB, "--scenarios", source, "--out", "/dev/full", *resume)
    assert result.exit_code == 6 and "not a regular file" in result.output


class _FillingHandle:
    """The output file of a disk that fills after ``room`` flushes."""

    def __init__(self, handle, room: int) -> None:
        self._handle, self._room = handle, room

    def flush(self) -> None:
        self._handle.flush()
        if self._room == 0:  # of the chunk being written, what reached the disk
            self._handle.truncate(self._end)
            self._handle.write("half a row,")
            self._handle.flush()
            raise OSError(errno.ENOSPC, "No space left on device")
        self._room -= 1
        self._end = self._handle.tell()

    def __getattr__(self, name: str):
        return getattr(self._handle, name)


def test_a_full_disk_in_a_batch_keeps_the_rows_and_resume_finishes_them(tmp_path, monkeypatch, serial):
    source, truth = serial
    real = batch.locked_csv

    @contextmanager
    def filling(output):
        with real(output) as handle:
            yield _FillingHandle(handle, room=2)

    monkeypatch.setattr(batch, "CHUNK", 4)
    monkeypatch.setattr(batch, "locked_csv", filling)
    out = tmp_path / "out.csv"
    full = invoke("batch", LAB, "--scenarios", source, "--out", out)
    assert full.exit_code == 6, full.output
    assert "No space left on device" in full.output and "--resume" in full.output
    kept = out.read_text().splitlines()
    assert len(kept) == 1 + 8 + 1 and kept[-1] == "half a row,"  # header, two chunks, the cut row
    monkeypatch.setattr(batch, "locked_csv", real)
    resumed = invoke("batch", LAB, "--scenarios", source, "--out", out, "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert rows(out) == truth


@settings(max_examples=12, deadline=None)
@given(data=st.data())
def test_a_resumed_file_cut_anywhere_is_refused_unchanged_or_finished(tmp_path_factory, serial, data):
    source, truth = serial
    whole = (Path(source).parent / "serial.csv").read_bytes()
    header = whole.index(b"\n") + 1
    cut = data.draw(st.integers(1, len(whole) - 1))
    out = tmp_path_factory.mktemp("cut") / "out.csv"
    out.write_bytes(whole[:cut])
    result = invoke("batch", LAB, "--scenarios", source, "--out", out, "--resume")
    if cut < header:  # inside the header: not this run's file for all one can tell
        assert result.exit_code == 2 and "header" in result.output
        assert out.read_bytes() == whole[:cut]
    else:
        assert result.exit_code == 0, result.output
        assert rows(out) == truth


def _dies_on_13(case, step, opf):
    if step.label == "13":
        os._exit(9)  # as a worker the kernel killed
    return _evaluate(case, step, opf)


_evaluate = batch.evaluate


def test_a_killed_worker_names_the_unfinished_scenarios_and_resume_finishes(tmp_path, monkeypatch, serial):
    source, truth = serial
    out = tmp_path / "out.csv"
    monkeypatch.setattr(batch, "CHUNK", 4)
    monkeypatch.setattr(batch, "evaluate", _dies_on_13)  # forked workers take the patched module
    killed = invoke("batch", LAB, "--scenarios", source, "--out", out, "--workers", "2")
    assert killed.exit_code == 6, killed.output
    assert "worker process ended" in killed.output and "--resume" in killed.output
    written = rows(out)
    assert "13" not in written and all(written[k] == truth[k] for k in written)  # whole rows only
    unfinished = [k for k in truth if k not in written]
    assert f"{len(unfinished)} scenarios unfinished ({', '.join(unfinished[:10])}" in killed.output
    monkeypatch.setattr(batch, "evaluate", _evaluate)
    resumed = invoke("batch", LAB, "--scenarios", source, "--out", out, "--resume", "--workers", "2")
    assert resumed.exit_code == 0, resumed.output
    assert rows(out) == truth


# ---- Dask ----------------------------------------------------------------------------


def test_a_scheduler_without_workers_is_an_environment_fault(tmp_path, monkeypatch, serial):
    distributed = pytest.importorskip("dask.distributed")
    source, _ = serial
    monkeypatch.setattr(cluster, "WORKERS_S", 0.5)
    with distributed.LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=":0") as empty:
        result = invoke(
            "batch", LAB, "--scenarios", source, "--out", tmp_path / "o.csv", "--scheduler", empty.scheduler_address
        )
    assert result.exit_code == 6, result.output
    assert "has no workers" in result.output
    assert not (tmp_path / "o.csv").exists()


def test_a_batch_refuses_a_cut_header_in_the_api_too(tmp_path, serial):
    source, _ = serial
    case = mgflow.load_case(LAB)
    out = tmp_path / "o.csv"
    out.write_text("scenario,sta")
    with pytest.raises(CaseError, match="no complete header"):
        run_batch(case, read_profile(source, case), out, resume=True)
    assert out.read_text() == "scenario,sta"
