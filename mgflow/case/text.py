"""Reading the text of an input file: UTF-8 (a leading byte-order mark is dropped), or a
CaseError that says where the first byte that is not UTF-8 stands."""

from __future__ import annotations

from pathlib import Path

from mgflow.errors import CaseError


def read_text(path: Path, what: str, source: str, table: str | None = None) -> str:
    """The text of ``path``; ``what`` names the file in messages ("the case file")."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CaseError(f"cannot read {what} {path}: {exc.strerror or exc}", source, table) from None
    except ValueError:  # a name no file can have: a NUL character in it
        raise CaseError(f"{what} {str(path)!r} is not a file name (it has a NUL character)", source, table) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise CaseError(
            f"{what} {path} is not UTF-8 text: byte 0x{data[exc.start]:02x} at line {line}, column {column} "
            "(save it as UTF-8)",
            source,
            table,
        ) from None
    return text.removeprefix("\ufeff")
