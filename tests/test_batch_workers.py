"""A batch's local worker processes: no more of them than chunks, and none outliving its
parent. Observed by what the processes do (the pool's size as asked, their pipes closing),
never by polling for processes within a time window: the former test watched /proc for the
workers of a running batch and failed whenever the batch was quicker than its poll."""

from __future__ import annotations

import contextlib
import math
import os
import select
import signal
import subprocess
import sys
from concurrent.futures import Future
from typing import Any, ClassVar

import pytest
from conftest import CASES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mgflow.studies.batch as batch
from mgflow import load_case
from mgflow.case.steps import Step

LAB = CASES / "lab_3dg.yaml"
GUARD_S = 300.0  # hang guards only: each wait ends as soon as its condition holds


class _Recording:
    """A ProcessPoolExecutor in this process that notes the pool size it was asked for."""

    sizes: ClassVar[list[int]] = []

    def __init__(self, max_workers: int, initializer: Any, initargs: tuple[Any, ...]) -> None:
        assert initializer is batch._init_worker and initargs[-1] == os.getpid()
        self.sizes.append(max_workers)

    def __enter__(self) -> _Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def submit(self, fn: Any, *args: Any) -> Future[Any]:
        future: Future[Any] = Future()
        future.set_result(fn(*args))
        return future


@settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(n_steps=st.integers(0, 6 * batch.CHUNK), workers=st.integers(2, 80))
def test_the_pool_is_capped_at_the_chunks(monkeypatch: pytest.MonkeyPatch, n_steps: int, workers: int) -> None:
    monkeypatch.setattr(batch, "ProcessPoolExecutor", _Recording)
    monkeypatch.setattr(_Recording, "sizes", [])
    monkeypatch.setattr(batch, "evaluate", lambda case, step, opf: {"scenario": step.label})
    monkeypatch.setattr(batch, "_WORKER_CASE", load_case(LAB))
    steps = [Step(str(k), (("V2", "p_kw", 1.0),)) for k in range(n_steps)]
    rows = [row["scenario"] for chunk in batch._execute(load_case(LAB), steps, False, workers, None) for row in chunk]
    assert sorted(rows, key=int) == [s.label for s in steps]
    assert _Recording.sizes == [max(1, min(workers, math.ceil(n_steps / batch.CHUNK)))]


# The batch's parent, run by `python -c`: each chunk reports its worker's pid and then
# blocks for ever, so that every worker is busy when the parent is killed. Forked workers
# inherit the parent's descriptors, the reporting pipe's and the `alive` pipe's.
_PARENT = """
import os, sys, threading
import mgflow.studies.batch as batch
from mgflow.cli import main

report = int(sys.argv[1])

def busy(steps, opf):
    os.write(report, b"%d\\n" % os.getpid())
    threading.Event().wait()

batch._run_chunk = busy
sys.argv = ["mgflow", "batch", *sys.argv[3:]]
main()
"""


def _line(fd: int) -> bytes:
    """One line from the pipe ``fd`` (its writers report one short line at a time)."""
    ready, _, _ = select.select([fd], [], [], GUARD_S)
    assert ready, "no worker reported its chunk"
    data = b""
    while not data.endswith(b"\n"):
        byte = os.read(fd, 1)
        assert byte, "the batch ended before its workers reported"
        data += byte
    return data


def test_busy_workers_end_with_their_killed_parent(tmp_path: Any) -> None:
    """A parent killed by SIGKILL stops no pool: every worker, blocked in its chunk, ends
    by itself. That a worker has ended is seen as its copy of the ``alive`` pipe closing:
    the pipe reads end-of-file once the parent and every worker have exited."""
    n_chunks = 3
    scenarios = tmp_path / "s.csv"
    scenarios.write_text("scenario,V2.p_kw\n" + "".join(f"{k},1.0\n" for k in range(batch.CHUNK * (n_chunks - 1) + 1)))
    alive_r, alive_w = os.pipe()
    report_r, report_w = os.pipe()
    args = [str(LAB), "--scenarios", str(scenarios), "--out", str(tmp_path / "o.csv"), "--workers", "50"]
    with open(tmp_path / "stderr", "wb") as stderr:
        parent = subprocess.Popen(
            [sys.executable, "-c", _PARENT, str(report_w), str(alive_w), *args],
            pass_fds=(report_w, alive_w),
            stderr=stderr,
            start_new_session=True,  # its workers share its process group: a failed test ends them all
        )
    os.close(alive_w)
    os.close(report_w)
    try:
        try:
            pids = {int(_line(report_r)) for _ in range(n_chunks)}
        except AssertionError:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(parent.pid, signal.SIGKILL)
            parent.wait()
            raise AssertionError((tmp_path / "stderr").read_text()) from None
        assert len(pids) == n_chunks and parent.pid not in pids  # one busy worker per chunk
    finally:
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        os.close(report_r)
    ready, _, _ = select.select([alive_r], [], [], GUARD_S)
    ended = bool(ready) and os.read(alive_r, 1) == b""
    os.close(alive_r)
    if not ended:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(parent.pid, signal.SIGKILL)  # this test's own workers, else left for ever
    assert ended, "a worker outlived its parent"
