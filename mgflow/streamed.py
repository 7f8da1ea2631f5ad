"""Files written as a run goes, below the output layer so that studies write them without it.

CSV output streamed row by row (batches, EOPF profiles): one writer at a time (the
file is locked), and a run killed at any point resumes exactly: a row cut off is dropped,
and a file of other columns is refused, unchanged. A place that cannot take the file (in
/proc, a device, a full disk) is an EnvironmentFaultError that says what was kept."""

from __future__ import annotations

import contextlib
import csv
import fcntl
import tempfile
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import IO, Any

from mgflow.errors import CaseError, EnvironmentFaultError


def check_writable(path: Path, option: str) -> None:
    """Make the directory and prove a file can be written there, or say why not."""
    for parent in (path, *path.parents):
        if parent.exists() and not parent.is_dir():
            raise CaseError(f"{option} {path}: {parent} is a file, not a directory", str(path))
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".mgflow-probe-"):
            pass
    except OSError as exc:
        raise EnvironmentFaultError(f"{option} {path}: cannot write there: {exc.strerror or exc}") from None


def read_finished(handle: IO[str], output: Path, header: list[str], key: str) -> dict[str, dict[str, str]]:
    """The rows an interrupted run finished, by their ``key`` column. A row cut off by a
    kill or a full disk is dropped (the file is cut back to its last complete line), and
    a file written with other columns (another case, or another kind of study) is refused."""
    handle.seek(0)
    text = handle.read()
    if not text:
        return {}
    last = text.rfind("\n")
    lines = text[: last + 1].splitlines()
    if not lines:
        raise CaseError(
            f"{output} holds no complete header line (a run killed as it began?): remove it or use another --out",
            str(output),
        )
    written = next(csv.reader(lines[:1]))
    if written != header:
        extra = [c for c in written if c not in header][:3]
        missing = [c for c in header if c not in written][:3]
        raise CaseError(
            f"{output} was written with other columns (not here: {', '.join(extra) or '-'}; missing: "
            f"{', '.join(missing) or '-'}): another case or another kind of study; use another --out",
            str(output),
        )
    if last < len(text) - 1:  # only once the file is known to be this run's
        with row_writes(output):
            handle.truncate(last + 1)
    return {row[key]: row for row in csv.DictReader(lines) if row.get(key)}


@contextmanager
def row_writes(output: Path) -> Iterator[None]:
    """Writes of rows to ``output``: an OSError (a full disk) says the rows before it stay."""
    try:
        yield
    except OSError as exc:
        raise EnvironmentFaultError(
            f"--out {output}: a row could not be written ({exc.strerror or exc}); the rows before it are kept: "
            "run again with --resume once there is room"
        ) from None


def refuse_special(output: Path) -> None:
    """A device or a pipe cannot take the rows (and /dev/full, /dev/zero read for ever)."""
    if output.exists() and not output.is_file():
        raise EnvironmentFaultError(f"--out {output} is not a regular file: name a file for the rows")


@contextmanager
def locked_csv(output: Path) -> Iterator[IO[str]]:
    """The output file, open for appending and held by this run alone."""
    fresh = not output.exists()
    refuse_special(output)
    try:
        handle = output.open("a+", newline="", encoding="utf-8")
    except OSError as exc:
        raise EnvironmentFaultError(f"--out {output}: cannot write there: {exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise CaseError(f"another mgflow run is writing {output}: wait for it or use another --out") from None
        yield handle
    except BaseException:
        with contextlib.suppress(OSError):  # a full disk fails the last flush again: its rows are lost already
            handle.close()
        if fresh and output.exists() and output.stat().st_size == 0:
            output.unlink()  # nothing was written: leave nothing behind
        raise
    with row_writes(output):
        handle.close()


def append_rows(
    stack: ExitStack, path: Path, header: list[str], key: str, resume: bool
) -> tuple[dict[str, dict[str, str]], Callable[[dict[str, Any]], None]]:
    """``path`` locked for the rest of ``stack`` and ready to take rows one by one: (the
    rows an earlier run finished, by ``key``, when resumed; what appends and flushes a
    row). A file with rows of an earlier run is refused without ``resume``."""
    if path.exists() and path.stat().st_size and not resume:
        raise CaseError(f"{path} holds an earlier run: pass --resume to finish it, or choose another --out", str(path))
    handle = stack.enter_context(locked_csv(path))
    done = read_finished(handle, path, header, key) if resume else {}
    writer = csv.DictWriter(handle, fieldnames=header, extrasaction="ignore")
    if handle.tell() == 0:
        with row_writes(path):
            writer.writeheader()

    def append(row: dict[str, Any]) -> None:
        with row_writes(path):
            writer.writerow(row)
            handle.flush()

    return done, append
