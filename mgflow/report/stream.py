"""CSV output streamed row by row (batches, EOPF profiles): one writer at a time (the
file is locked), and a run killed at any point resumes exactly: a row cut off is dropped,
and a file of other columns is refused."""

from __future__ import annotations

import csv
import fcntl
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import IO, Any

from mgflow.errors import CaseError


def read_finished(handle: IO[str], output: Path, header: list[str], key: str) -> dict[str, dict[str, str]]:
    """The rows an interrupted run finished, by their ``key`` column. A row cut off by a
    kill or a full disk is dropped (the file is cut back to its last complete line), and
    a file written with other columns (another case, or another kind of study) is refused."""
    handle.seek(0)
    text = handle.read()
    if not text:
        return {}
    last = text.rfind("\n")
    if last < len(text) - 1:
        handle.truncate(last + 1)
        text = text[: last + 1]
    lines = text.splitlines()
    written = next(csv.reader(lines[:1]), [])
    if written != header:
        extra = [c for c in written if c not in header][:3]
        missing = [c for c in header if c not in written][:3]
        raise CaseError(
            f"{output} was written with other columns (not here: {', '.join(extra) or '-'}; missing: "
            f"{', '.join(missing) or '-'}): another case or another kind of study; use another --out",
            str(output),
        )
    return {row[key]: row for row in csv.DictReader(lines) if row.get(key)}


@contextmanager
def locked_csv(output: Path) -> Iterator[IO[str]]:
    """The output file, open for appending and held by this run alone."""
    fresh = not output.exists()
    handle = output.open("a+", newline="", encoding="utf-8")
    try:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise CaseError(f"another mgflow run is writing {output}: wait for it or use another --out") from None
        yield handle
    except BaseException:
        handle.close()
        if fresh and output.exists() and output.stat().st_size == 0:
            output.unlink()  # nothing was written: leave nothing behind
        raise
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
        writer.writeheader()

    def append(row: dict[str, Any]) -> None:
        writer.writerow(row)
        handle.flush()

    return done, append
