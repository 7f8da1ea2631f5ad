"""Output directories: checked before any work is done, written as one run, with a
manifest of what each run wrote.

A directory that holds files of no mgflow run is refused (unless forced) so that a run
never mixes its files with another's. The manifest names the command that wrote each
file and its case: the files an earlier run of the same command wrote and this run does
not write again are removed, so no stale file of another case stays beside the new ones,
while another command's files (a simulation beside its modes) stay, and a file of another
case that a run replaces is said. A run's files are staged under hidden temporary names and
put in place only once every one of them is written, then the manifest, then the earlier
run's stale files go: a full disk leaves the earlier run as it was, never half of a file
nor a mix of the two runs' files. A file is created with the mode bits the umask gives
(0666 & ~umask), as ``open`` would: tempfile's 0600 would survive the rename.
"""

from __future__ import annotations

import json
import os
import secrets
import stat
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mgflow.errors import CaseError, EnvironmentFaultError
from mgflow.streamed import check_writable

MANIFEST = "mgflow-manifest.json"


def _new_temporary(path: Path, mode: str) -> tuple[IO[Any], Path]:
    """A new hidden file beside ``path`` (open, and its name), its mode bits those of the umask."""
    text = "b" not in mode
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC
    while True:
        name = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        try:
            descriptor = os.open(name, flags, 0o666)
        except FileExistsError:  # another run's temporary of the same name: draw again
            continue
        return os.fdopen(descriptor, mode, encoding="utf-8" if text else None, newline="" if text else None), name


def _written_temporary(path: Path, writer: Callable[[IO[Any]], None], mode: str) -> Path:
    """``writer``'s output in a complete temporary file beside ``path``; none left on failure."""
    handle, name = _new_temporary(path, mode)
    try:
        with handle:
            writer(handle)
    except BaseException:
        name.unlink(missing_ok=True)
        raise
    return name


@contextmanager
def atomic_file(path: Path, mode: str = "w") -> Iterator[IO[Any]]:
    """A file that appears under ``path`` only once it is complete."""
    handle, name = _new_temporary(path, mode)
    try:
        with handle:
            yield handle
        os.replace(name, path)
    except BaseException:
        name.unlink(missing_ok=True)
        raise


def write_file(path: Path, text: str, option: str) -> None:
    """One file written atomically, or an EnvironmentFaultError that says it was not."""
    try:
        with atomic_file(path) as handle:
            handle.write(text)
    except OSError as exc:
        raise EnvironmentFaultError(f"{option} {path}: not written: {exc.strerror or exc}") from None


@dataclass
class Manifest:
    """What the runs in a directory wrote: file name -> command, and -> case."""

    files: dict[str, str] = field(default_factory=dict)
    cases: dict[str, str] = field(default_factory=dict)

    def owner(self, name: str) -> tuple[str, str | None]:
        return self.files[name], self.cases.get(name)

    def text(self) -> str:
        files = dict(sorted(self.files.items()))
        cases = {name: self.cases[name] for name in files if name in self.cases}
        return json.dumps({"files": files, "cases": cases}, indent=2) + "\n"


class OutputDir:
    """A directory one command writes; ``finish`` puts the run's files in place."""

    def __init__(self, path: Path, option: str, command: str, *, force: bool = False, case: str | None = None) -> None:
        self.path = path
        self.option = option
        self.command = command
        self.case = case
        self.staged: dict[str, Path] = {}  # file -> its complete temporary
        self.committed: list[str] = []  # written before the end: streamed or checkpointed
        self.failed: list[str] = []
        self.reasons: list[str] = []
        self.replaced = ""  # the files of earlier runs of other cases (or commands) this run replaced
        self._said: set[str] = set()
        # a run that ends in an error before finish (or at exit) leaves no temporary behind
        weakref.finalize(self, _remove_all, self.staged)
        check_writable(path, option)
        self.previous = read_manifest(path, option)
        self.manifest = Manifest(dict(self.previous.files), dict(self.previous.cases)) if self.previous else Manifest()
        others = [p.name for p in path.iterdir() if not p.name.startswith(".") and p.name != MANIFEST]
        if others and self.previous is None and not force:
            raise CaseError(
                f"{option} {path} is not empty and holds no earlier mgflow run ({', '.join(sorted(others)[:5])}"
                f"{' ...' if len(others) > 5 else ''}): choose an empty directory or pass --force",
                str(path),
            )

    @property
    def written(self) -> list[str]:
        return [*self.committed, *(name for name in self.staged if name not in self.committed)]

    def write(self, name: str, writer: Callable[[IO[Any]], None], mode: str = "w") -> Path:
        """Stage one file through ``writer(handle)``; a failure is remembered, not raised."""
        target = self.path / name
        try:
            staged = _written_temporary(target, writer, mode)
        except OSError as exc:
            self.failed.append(name)
            self.reasons.append(f"{name} ({exc.strerror or exc})")
        else:
            if name in self.staged:
                self.staged[name].unlink(missing_ok=True)
            self.staged[name] = staged
        return target

    def write_text(self, name: str, text: str) -> Path:
        def put(handle: IO[Any]) -> None:
            handle.write(text)

        return self.write(name, put)

    def stream(self, name: str) -> Path:
        """A file the command appends to as it goes (it cannot be written atomically):
        listed in the manifest at once, so that a killed run's directory is still known
        as mgflow's and can be resumed."""
        self._commit(name)
        return self.path / name

    def checkpoint(self, name: str, text: str) -> Path:
        """A file written now, before the run ends (what is done so far survives a kill),
        and listed in the manifest at once. From then on the directory holds this run,
        partly: the earlier run's files of this command are removed first."""
        if self._remove_stale(keep={name, *self.committed}):
            self._write_manifest()
        try:
            with atomic_file(self.path / name) as handle:
                handle.write(text)
        except OSError as exc:
            raise EnvironmentFaultError(
                f"{self.option} {self.path / name}: not written: {exc.strerror or exc}"
            ) from None
        self._commit(name)
        return self.path / name

    def _commit(self, name: str) -> None:
        if name not in self.committed:
            self.committed.append(name)
        self._note_replaced([name])
        self._own(name)
        self._write_manifest()

    def _own(self, name: str) -> None:
        self.manifest.files[name] = self.command
        if self.case is None:
            self.manifest.cases.pop(name, None)
        else:
            self.manifest.cases[name] = self.case

    def _write_manifest(self) -> None:
        try:
            with atomic_file(self.path / MANIFEST) as handle:
                handle.write(self.manifest.text())
        except OSError as exc:
            raise EnvironmentFaultError(
                f"{self.option} {self.path / MANIFEST}: not written: {exc.strerror or exc}"
            ) from None

    def _stale(self, keep: set[str]) -> list[str]:
        """The earlier run's files of this command that this run does not write."""
        previous = self.previous.files if self.previous else {}
        return [name for name, command in previous.items() if command == self.command and name not in keep]

    def _remove_stale(self, keep: set[str]) -> bool:
        """Remove the earlier run's files this run does not write; whether any were."""
        stale = [name for name in self._stale(keep) if name in self.manifest.files]
        self._note_replaced(stale)
        for name in stale:
            (self.path / name).unlink(missing_ok=True)
            del self.manifest.files[name]
            self.manifest.cases.pop(name, None)
        return bool(stale)

    def _note_replaced(self, names: list[str]) -> None:
        """Remember the files of an earlier run of another case or command that go."""
        if self.previous is None:
            return
        for name in names:
            if name in self._said or name not in self.previous.files:
                continue
            self._said.add(name)
            command, case = self.previous.owner(name)
            if (command, case) != (self.command, self.case):
                run = f"mgflow {command} {case or '(case not recorded)'}"
                self.replaced += f"{'; ' if self.replaced else ''}{name} of {run}"

    def finish(self) -> list[Path]:
        """Put the staged files in place, then the manifest, then remove the stale files
        of an earlier run; or, when a file could not be written, leave the directory as
        it was and raise an EnvironmentFaultError naming every file not written."""
        if self.failed:
            self._discard()
            kept = f"; kept from this run: {', '.join(self.committed)}" if self.committed else ""
            raise EnvironmentFaultError(
                f"{self.option} {self.path}: not written: {', '.join(self.reasons)}; nothing else of this run "
                f"was put there (the directory holds what it held before{kept})"
            )
        self._note_replaced(list(self.staged))
        for name in self.staged:
            self._own(name)
        # listed before they appear and unlisted after the stale ones went: a kill at any
        # point leaves no file of mgflow's outside the manifest
        try:
            self._write_manifest()
        except EnvironmentFaultError:
            self._discard()
            raise
        for name, staged in self.staged.items():
            try:
                os.replace(staged, self.path / name)
            except OSError as exc:
                raise EnvironmentFaultError(
                    f"{self.option} {self.path / name}: not written: {exc.strerror or exc}"
                ) from None
        if self._remove_stale(keep=set(self.written)):
            self._write_manifest()
        return [self.path / name for name in self.written]

    def _discard(self) -> None:
        _remove_all(self.staged)


def _remove_all(staged: dict[str, Path]) -> None:
    for path in staged.values():
        path.unlink(missing_ok=True)
    staged.clear()


def _plain_name(path: Path, name: str) -> bool:
    """A file of ``path`` itself: a name with no directory part, and no directory."""
    if not name or name in (".", "..", MANIFEST) or name != Path(name).name or "\0" in name:
        return False
    try:
        return not stat.S_ISDIR((path / name).lstat().st_mode)
    except FileNotFoundError:
        return True


def read_manifest(path: Path, option: str) -> Manifest | None:
    """The directory's manifest, None when it has none (or one mgflow cannot read); a
    manifest that names anything but a file of this directory (a directory, ``..``, a
    path) is refused: the run would remove it as its own."""
    manifest = path / MANIFEST
    if not manifest.is_file():
        return None
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):  # unreadable, or nested past the decoder's depth
        return None
    files = data.get("files") if isinstance(data, dict) else None
    cases = data.get("cases", {}) if isinstance(data, dict) else None
    if not isinstance(files, dict) or not isinstance(cases, dict):
        return None
    for name in files:
        if not _plain_name(path, name):
            raise CaseError(
                f"{option} {path}: its {MANIFEST} names {name!r}, which is not a file of this directory (the "
                f"manifest was changed by hand or is another program's): remove it, or choose another {option}",
                str(manifest),
            )
    return Manifest(
        {name: str(command) for name, command in files.items()},
        {str(name): str(case) for name, case in cases.items() if name in files},
    )
