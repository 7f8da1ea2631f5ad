"""Independent calls of one compiled function (a perturbed period, a block of Phi's
columns, a carrier's transition matrix) run in this process on threads, on local worker
processes or on an existing Dask distributed cluster.

Every executor runs the same compiled code on the same inputs, one call at a time or side
by side in CasADi's thread map (each column of a call its own arithmetic), so the results are
the same to the bit. The calls are cut into CHUNKS_PER_WORKER contiguous chunks a worker: a
chunk's inputs are states (1.7 kB each on pss_9dg) and its outputs a block of Phi, small
beside a chunk's integration. Measured on pss_9dg's ND on 2 local workers, 1, 2, 4 and 16
chunks a worker take 8.94, 9.09, 9.13 and 9.28 s: two keep a worker busy when another is
slower (a cluster's machines differ) at 2 % of the time.
A worker loads the library once (a Dask worker that lacks the file receives its bytes
once); a local worker ends with its parent.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import casadi as ca
import numpy as np

from mgflow.cluster import connect, exit_with_parent
from mgflow.errors import EnvironmentFaultError
from mgflow.network import FloatArray
from mgflow.periodic.compiled import load_library, ready_cache

SIDE_BY_SIDE = 256  # calls a map takes in one go: Python's cost a call shared, inputs still small
CHUNKS_PER_WORKER = 2  # two a worker: one waiting when the other returns, no idle worker at the end
Call = tuple[Any, ...]


@dataclass(frozen=True)
class Library:
    """A compiled function: its name and the shared library it is in."""

    name: str
    path: Path


def run_calls(library: Library, calls: Sequence[Call]) -> list[list[FloatArray]]:
    """The outputs of each call, in order."""
    function = load_library(library.name, library.path)
    return [_outputs(function(*call)) for call in calls]


def _outputs(result: Any) -> list[FloatArray]:
    """A call's outputs as arrays (CasADi returns a lone output bare)."""
    parts = [result] if isinstance(result, ca.DM) else list(result)
    return [np.asarray(out, dtype=float) for out in parts]


class Executor(Protocol):
    workers: int

    def run(self, library: Library, calls: Sequence[Call]) -> list[list[FloatArray]]: ...

    def close(self) -> None: ...


class InProcess:
    """This process: up to SIDE_BY_SIDE calls at once in CasADi's map, on ``threads`` threads."""

    def __init__(self, threads: int) -> None:
        self.workers = max(1, threads)
        self._mapped: dict[tuple[Library, int], ca.Function] = {}

    def run(self, library: Library, calls: Sequence[Call]) -> list[list[FloatArray]]:
        if len(calls) == 1:
            return run_calls(library, calls)
        out: list[list[FloatArray]] = []
        for first in range(0, len(calls), SIDE_BY_SIDE):
            out += self._side_by_side(library, calls[first : first + SIDE_BY_SIDE])
        return out

    def _side_by_side(self, library: Library, calls: Sequence[Call]) -> list[list[FloatArray]]:
        count = len(calls)
        key = (library, count)
        if key not in self._mapped:
            function = load_library(library.name, library.path)
            self._mapped[key] = function.map(count, "thread", min(count, self.workers))
        mapped = self._mapped[key]
        inputs = [
            np.hstack([np.atleast_2d(np.asarray(call[i], dtype=float).T).T for call in calls])
            for i in range(len(calls[0]))
        ]
        outputs = _outputs(mapped(*inputs))
        return [[np.hsplit(o, count)[k] for o in outputs] for k in range(count)]

    def close(self) -> None:
        self._mapped.clear()


def _start_worker(parent_pid: int) -> None:
    threading.Thread(target=exit_with_parent, args=(parent_pid,), daemon=True).start()


class LocalProcesses:
    """``workers`` processes of this machine, started once and kept for the run."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._pool = ProcessPoolExecutor(max_workers=workers, initializer=_start_worker, initargs=(os.getpid(),))

    def run(self, library: Library, calls: Sequence[Call]) -> list[list[FloatArray]]:
        chunks = chunked(calls, self.workers * CHUNKS_PER_WORKER)
        try:
            return [out for part in self._pool.map(run_calls, [library] * len(chunks), chunks) for out in part]
        except BrokenProcessPool:
            raise EnvironmentFaultError(
                "a worker process of --workers ended (killed, or out of memory) before its task was done; "
                "run again, with fewer --workers or none"
            ) from None

    def close(self) -> None:
        self._pool.shutdown(cancel_futures=True)


def _run_shipped(blob: bytes, library: Library, calls: Sequence[Call]) -> list[list[FloatArray]]:
    """On a Dask worker: the library where the client has it, else written once from its bytes."""
    if not library.path.exists():
        local = ready_cache() / library.path.name
        if not local.exists():
            partial = local.with_suffix(f".{os.getpid()}.part")
            partial.write_bytes(blob)
            partial.replace(local)
        library = Library(library.name, local)
    return run_calls(library, calls)


class DaskCluster:
    """The workers of a Dask distributed scheduler (as ``mgflow batch --scheduler``)."""

    def __init__(self, address: str) -> None:
        try:
            from dask.distributed import Client
        except ImportError:
            raise EnvironmentFaultError("--scheduler needs dask.distributed: pip install 'mgflow[dask]'") from None
        self._client = connect(Client, address)
        self.workers = max(1, len(self._client.scheduler_info().get("workers", {})))
        self._blobs: dict[Path, Any] = {}

    def run(self, library: Library, calls: Sequence[Call]) -> list[list[FloatArray]]:
        if library.path not in self._blobs:
            self._blobs[library.path] = self._client.scatter(library.path.read_bytes(), broadcast=True)
        chunks = chunked(calls, self.workers * CHUNKS_PER_WORKER)
        futures = [
            self._client.submit(_run_shipped, self._blobs[library.path], library, chunk, pure=False) for chunk in chunks
        ]
        return [out for part in self._client.gather(futures) for out in part]

    def close(self) -> None:
        self._client.close()


def executor(workers: int | None, scheduler: str | None, threads: int) -> Executor:
    """Dask when a scheduler is given, else ``workers`` local processes, else this process
    on ``threads`` threads."""
    if scheduler is not None:
        return DaskCluster(scheduler)
    if workers is not None:
        return LocalProcesses(workers)
    return InProcess(threads)


def chunked(calls: Sequence[Call], parts: int) -> list[list[Call]]:
    """The calls in at most ``parts`` contiguous chunks of sizes differing by one at most."""
    count = max(1, min(parts, len(calls)))
    bounds = np.linspace(0, len(calls), count + 1).round().astype(int)
    return [list(calls[bounds[k] : bounds[k + 1]]) for k in range(count)]
