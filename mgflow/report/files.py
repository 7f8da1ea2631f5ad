"""A result's files (``result.files()``) written into an output directory."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from mgflow.report.output import OutputDir
from mgflow.results import FileContent


def write_files(out: OutputDir | None, files: Callable[[], Mapping[str, FileContent]]) -> None:
    """The files of ``files()`` (a result's ``files``) into ``out``; where there is no
    ``--out``, none, and ``files`` is not called."""
    if out is None:
        return
    for name, content in files().items():
        if isinstance(content, str):
            out.write_text(name, content)
        else:
            out.write(name, content)
