"""Output directories: checked before any work is done, written file by file atomically,
with a manifest of what a run wrote.

A directory that holds files of no mgflow run is refused (unless forced) so that a run
never mixes its files with another's. The manifest names the command that wrote each
file: the files an earlier run of the same command wrote and this run does not write
again are removed, so no stale file of another case stays beside the new ones, while
another command's files (a simulation beside its modes) stay. Every file is written
under a temporary name and renamed: a full disk or a killed run leaves the previous
file or none, never half of one.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from mgflow.errors import CaseError, EnvironmentFaultError

MANIFEST = "mgflow-manifest.json"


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


@contextmanager
def atomic_file(path: Path, mode: str = "w") -> Iterator[IO[Any]]:
    """A file that appears under ``path`` only once it is complete."""
    text = "b" not in mode
    handle: IO[Any] = tempfile.NamedTemporaryFile(  # noqa: SIM115 (closed below, then renamed)
        mode,
        dir=path.parent,
        prefix=f".{path.name}.",
        suffix=".tmp",
        delete=False,
        encoding="utf-8" if text else None,
        newline="" if text else None,
    )
    try:
        with handle:
            yield handle
        os.replace(handle.name, path)
    except BaseException:
        Path(handle.name).unlink(missing_ok=True)
        raise


def write_file(path: Path, text: str, option: str) -> None:
    """One file written atomically, or an EnvironmentFaultError that says it was not."""
    try:
        with atomic_file(path) as handle:
            handle.write(text)
    except OSError as exc:
        raise EnvironmentFaultError(f"{option} {path}: not written: {exc.strerror or exc}") from None


class OutputDir:
    """A directory one command writes; ``finish`` writes the manifest."""

    def __init__(self, path: Path, option: str, command: str, *, force: bool = False) -> None:
        self.path = path
        self.option = option
        self.command = command
        self.written: list[str] = []
        self.failed: list[str] = []
        self.reasons: list[str] = []
        check_writable(path, option)
        self.previous = _manifest_files(path)  # file -> the command that wrote it
        others = [p.name for p in path.iterdir() if not p.name.startswith(".") and p.name != MANIFEST]
        if others and self.previous is None and not force:
            raise CaseError(
                f"{option} {path} is not empty and holds no earlier mgflow run ({', '.join(sorted(others)[:5])}"
                f"{' ...' if len(others) > 5 else ''}): choose an empty directory or pass --force",
                str(path),
            )

    def write(self, name: str, writer: Callable[[IO[Any]], None], mode: str = "w") -> Path:
        """Write one file through ``writer(handle)``; a failure is remembered, not raised."""
        target = self.path / name
        try:
            with atomic_file(target, mode) as handle:
                writer(handle)
        except OSError as exc:
            self.failed.append(name)
            self.reasons.append(f"{name} ({exc.strerror or exc})")
        else:
            self.written.append(name)
        return target

    def stream(self, name: str) -> Path:
        """A file the command appends to as it goes (it cannot be written atomically):
        listed in the manifest at once, so that a killed run's directory is still known
        as mgflow's and can be resumed."""
        self.written.append(name)
        with atomic_file(self.path / MANIFEST) as handle:
            handle.write(self._manifest())
        return self.path / name

    def _manifest(self) -> str:
        files = dict(self.previous or {}) | dict.fromkeys(self.written, self.command)
        return json.dumps({"files": dict(sorted(files.items()))}, indent=2) + "\n"

    def write_text(self, name: str, text: str) -> Path:
        def put(handle: IO[Any]) -> None:
            handle.write(text)

        return self.write(name, put)

    def finish(self) -> list[Path]:
        """Write the manifest, remove the stale files of an earlier run, and raise an
        EnvironmentFaultError naming every file that could not be written."""
        # a file that failed now keeps its earlier version (written atomically, it is whole)
        previous = self.previous or {}
        stale = [
            name
            for name, command in previous.items()
            if command == self.command and name not in self.written and name not in self.failed
        ]
        for name in stale:
            (self.path / name).unlink(missing_ok=True)
            del previous[name]
        if not self.failed:
            self.write_text(MANIFEST, self._manifest())
        if self.failed:
            raise EnvironmentFaultError(
                f"{self.option} {self.path}: not written: {', '.join(self.reasons)}"
                + (f"; written: {', '.join(self.written)}" if self.written else "")
            )
        return [self.path / name for name in self.written]


def _manifest_files(path: Path) -> dict[str, str] | None:
    """File name -> the command that wrote it, from a directory's manifest."""
    manifest = path / MANIFEST
    if not manifest.is_file():
        return None
    try:
        files = json.loads(manifest.read_text(encoding="utf-8")).get("files")
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(files, dict):
        return None
    return {str(name): str(command) for name, command in files.items() if "/" not in str(name)}
