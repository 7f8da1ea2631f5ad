"""The shape every result shares: a status, its timings, and tables of rows keyed by
element id, with ``to_dict``/``to_json`` (what ``--json`` prints), ``to_frames``, and
``files`` (what ``--out`` writes: each file's name and its content).

Results are frozen: a study that adds to a result (the EOPF's re-check, its stability
check, the command line's load time) makes a new one with ``dataclasses.replace``.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from types import MappingProxyType
from typing import IO, TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    import pandas as pd


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, KeyedTable):
        return value.records()
    if isinstance(value, MappingProxyType):
        return dict(value)
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def _null_non_finite(value: Any) -> Any:
    """JSON has no NaN or infinity (a diverged iteration has them): write null."""
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: _null_non_finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_null_non_finite(v) for v in value]
    if isinstance(value, KeyedTable):
        return _null_non_finite(value.records())
    return value


def to_json(data: Mapping[str, Any]) -> str:
    return json.dumps(_null_non_finite(data), indent=2, default=_plain, allow_nan=False)


def _plain_values(values: Any) -> list[Any]:
    return values.tolist() if isinstance(values, np.ndarray) else list(values)


class KeyedTable:
    """The rows of one kind of element as equal-length columns, each row found by its id
    in O(1). Iterating gives the rows as dicts, built on first use (a 10,000-bus result
    need not pay for dicts it never reads); ``columns`` gives the arrays.

    It also reads as the list of rows it replaced: an int that is not an id is a position
    (``table[0]``, ``table[-1]``), a slice a list of rows, and it equals that list."""

    __slots__ = ("_columns", "_index", "_records", "key")

    def __init__(self, columns: Mapping[str, Any], key: str = "id") -> None:
        lengths = {name: len(values) for name, values in columns.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"columns of different lengths: {lengths}")
        if key not in columns:
            raise ValueError(f"no {key!r} column among {list(columns)}")
        self._columns = MappingProxyType(dict(columns))
        self.key = key
        self._records: list[dict[str, Any]] | None = None
        self._index: dict[Any, int] | None = None

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]], key: str = "id", names: Sequence[str] = ()) -> KeyedTable:
        """A table of row dicts (the columns are the union of their keys, in order; a row
        without one has None there). ``names`` are the columns of an empty table."""
        columns: list[str] = list(names)
        for row in rows:
            columns += [name for name in row if name not in columns]
        if key not in columns:
            columns.insert(0, key)
        return cls({name: [row.get(name) for row in rows] for name in columns}, key)

    @property
    def columns(self) -> Mapping[str, Any]:
        return self._columns

    @property
    def ids(self) -> list[Any]:
        return _plain_values(self._columns[self.key])

    def column(self, name: str) -> Any:
        return self._columns[name]

    def records(self) -> list[dict[str, Any]]:
        if self._records is None:
            names = list(self._columns)
            values = [_plain_values(c) for c in self._columns.values()]
            self._records = [dict(zip(names, row, strict=True)) for row in zip(*values, strict=True)]
        return self._records

    def _positions(self) -> dict[Any, int]:
        if self._index is None:
            self._index = {element: k for k, element in enumerate(self.ids)}
        return self._index

    def _position(self, element_id: Any) -> int:
        try:
            return self._positions()[element_id]
        except KeyError:
            raise KeyError(f"no {element_id!r} among the {self.key}s of this table") from None

    def __getitem__(self, element_id: Any) -> Any:
        if isinstance(element_id, slice):
            return self.records()[element_id]
        if element_id not in self._positions() and isinstance(element_id, int) and not isinstance(element_id, bool):
            return self.records()[element_id]
        return self.records()[self._position(element_id)]

    def __eq__(self, other: object) -> bool:
        if isinstance(other, KeyedTable):
            return self.key == other.key and self.records() == other.records()
        if isinstance(other, list):
            return self.records() == other
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]  # equal to a list, which has none

    def __contains__(self, element_id: object) -> bool:
        return element_id in self._positions()

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.records())

    def __len__(self) -> int:
        return len(self._columns[self.key])

    def __bool__(self) -> bool:
        return len(self) > 0

    def __repr__(self) -> str:
        return f"KeyedTable({len(self)} rows by {self.key!r}: {', '.join(self._columns)})"

    def to_frame(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame({name: _plain_values(v) for name, v in self._columns.items()}).set_index(self.key)


FileWriter = Callable[[IO[str]], None]
# A file of a result: its whole text, or what writes it into the open file (newline="").
FileContent = str | FileWriter


def rows_csv(rows: Sequence[Mapping[str, Any]], names: Sequence[str] = (), lineterminator: str = "\r\n") -> FileWriter:
    """What writes ``rows`` as CSV under the header ``names`` (by default the union of the
    rows' keys, in order). csv's own line ending (CRLF) by default: the tables of solve,
    opf and sweep have always been written with it."""
    columns: list[str] = list(names)
    if not names:
        for row in rows:
            columns += [key for key in row if key not in columns]

    def write(handle: IO[str]) -> None:
        writer = csv.DictWriter(handle, fieldnames=columns, lineterminator=lineterminator)
        writer.writeheader()
        writer.writerows(rows)

    return write


def columns_csv(columns: Mapping[str, Any]) -> FileWriter:
    """What writes equal-length numeric columns as CSV, ten significant digits a value."""

    def write(handle: IO[str]) -> None:
        names = list(columns)
        data = np.column_stack([np.asarray(columns[name], dtype=float) for name in names])
        np.savetxt(handle, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")

    return write


def table_files(data: Mapping[str, Any], tables: Sequence[str], json_name: str) -> dict[str, FileContent]:
    """``data`` as ``json_name`` plus ``<table>.csv`` for each table named in ``tables``
    that has rows in ``data``."""
    files: dict[str, FileContent] = {json_name: to_json(data) + "\n"}
    for name in tables:
        rows = data.get(name)
        if rows:
            files[f"{name}.csv"] = rows_csv(rows)
    return files


class Result(Protocol):
    """What every result of mgflow has (power flow, EOPF, profile, sweep, batch,
    simulation, validation, modes)."""

    @property
    def status(self) -> str: ...

    @property
    def timings_s(self) -> Mapping[str, float]: ...

    def tables(self) -> Mapping[str, KeyedTable]: ...

    def to_dict(self) -> dict[str, Any]: ...

    def to_json(self) -> str: ...

    def to_frames(self) -> dict[str, pd.DataFrame]: ...

    def files(self) -> Mapping[str, FileContent]: ...


class ResultMethods:
    """``to_json`` and ``to_frames`` from a result's ``to_dict`` and ``tables``; no files."""

    def tables(self) -> Mapping[str, KeyedTable]:
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    def to_json(self) -> str:
        return to_json(self.to_dict())

    def to_frames(self) -> dict[str, pd.DataFrame]:
        """One pandas DataFrame per table, indexed by its key."""
        return {name: table.to_frame() for name, table in self.tables().items()}

    def files(self) -> Mapping[str, FileContent]:
        """The files of ``--out``, in the order they are written: none for a result whose
        command has no ``--out`` (validate, modes) or streams its rows there (batch)."""
        return {}
