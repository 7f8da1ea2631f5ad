"""Reading case files: YAML with optional CSV tables, checked key by key against the schema."""

from __future__ import annotations

import csv
import difflib
import math
import re
from collections.abc import Mapping
from operator import itemgetter
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgflow.case import schema
from mgflow.case.keys import FLAG, NUMBER_LIST, PHASE_NUMBER
from mgflow.case.model import Case
from mgflow.case.schema import GROUP, NUMBER, PAIR, ROWS, STRING, STRING_LIST, Key
from mgflow.case.text import read_text
from mgflow.case.yamlfile import load_yaml
from mgflow.errors import CaseError, UnbalancedCaseError
from mgflow.unbalanced.allocation import collector_paused


def load_case(path: str | Path) -> Case:
    """Read and validate a case: a YAML case file, or a MATPOWER ``.m`` file."""
    path = Path(path)
    if path.suffix.lower() == ".m":
        from mgflow.case.matpower import read_matpower

        with collector_paused():  # as Case.from_dict: the matrices and rows made hold no cycles
            return read_matpower(path)
    source = str(path)
    data = load_yaml(path, "the case file", source)
    if not isinstance(data, Mapping):
        raise CaseError("a case file must be a YAML mapping (key: value) at the top level", source)
    data = dict(data)
    for name in schema.CSV_TABLES:
        if isinstance(data.get(name), str):
            data[name] = read_csv_table(path.parent / data[name], name, source)
    from mgflow.case.unbalanced import unbalanced_key

    key = unbalanced_key(data)
    if key is not None:
        raise UnbalancedCaseError(
            f"an unbalanced case (it has {key}): mgflow solve takes it, in phase coordinates; "
            "the balanced studies do not",
            source,
            key=key,
        )
    return Case.from_dict(data, source)


def read_csv_table(path: Path, table: str, case_source: str) -> list[dict[str, Any]]:
    """Rows of a CSV table; nested keys are flattened with a dot, empty cells are absent.
    Lines starting with '#' are comments (a header saying where numbers come from);
    messages give the file's own line numbers."""
    lines = read_text(path, "the CSV file", case_source, table).splitlines()
    numbered = [(k, line) for k, line in enumerate(lines, start=1) if not line.lstrip().startswith("#")]
    parsed = _csv_rows(path, numbered, case_source, table)
    if not parsed:
        raise CaseError(f"CSV file {path} is empty: it needs a header row", case_source, table)
    header_line, header_cells = parsed[0]
    header = [cell.strip() for cell in header_cells]
    for k, name in enumerate(header):
        if name in header[:k]:
            raise CaseError(f"{path} line {header_line}: column {name!r} appears twice", case_source, table)
        if not name:
            raise CaseError(f"{path} line {header_line}: column {k + 1} has no name", case_source, table)
    result: list[dict[str, Any]] = []
    for number, cells in parsed[1:]:
        if not any(cell.strip() for cell in cells):
            continue
        if len(cells) != len(header):
            raise CaseError(
                f"{path} line {number}: {len(cells)} cells, the header has {len(header)}",
                case_source,
                table,
            )
        row: dict[str, Any] = {}
        for column, cell in zip(header, cells, strict=True):
            if cell.strip() == "":
                continue
            target = row
            *groups, last = column.split(".")
            for depth, group in enumerate(groups):
                target = target.setdefault(group, {})
                if not isinstance(target, dict):
                    whole = ".".join(groups[: depth + 1])
                    raise CaseError(
                        f"{path} line {number}: columns {whole!r} and {column!r} both fill {whole} (give one)",
                        case_source,
                        table,
                        key=column,
                    )
            if isinstance(target.get(last), dict):
                raise CaseError(
                    f"{path} line {number}: columns {column!r} and {column}.* both fill {column} (give one)",
                    case_source,
                    table,
                    key=column,
                )
            target[last] = cell.strip()
        result.append(row)
    return result


def _csv_rows(path: Path, numbered: list[tuple[int, str]], case_source: str, table: str) -> list[tuple[int, list[str]]]:
    """(line number, cells) of each CSV record; a quoted cell may span lines."""
    records: list[tuple[int, list[str]]] = []
    reader = csv.reader(line for _, line in numbered)
    try:
        for cells in reader:
            records.append((numbered[max(reader.line_num - 1, 0)][0] if numbered else 1, cells))
    except csv.Error as exc:
        line = numbered[min(reader.line_num, len(numbered)) - 1][0] if numbered else 1
        raise CaseError(f"{path} line {line}: not valid CSV ({exc})", case_source, table) from None
    return records


class _Context:
    def __init__(
        self,
        source: str,
        table: str | None = None,
        row: str | None = None,
        prefix: str = "",
        errors: list[CaseError] | None = None,
    ) -> None:
        self.source = source
        self.table = table
        self.row = row
        self.prefix = prefix
        self.errors: list[CaseError] = [] if errors is None else errors  # shared by nested contexts

    def error(self, key: str, message: str) -> CaseError:
        return CaseError(message, self.source, self.table, self.row, self.prefix + key)

    def nested(self, key: str) -> _Context:
        if self.table is None:
            return _Context(self.source, key, None, "", self.errors)
        return _Context(self.source, self.table, self.row, f"{self.prefix}{key}.", self.errors)

    def table_context(self, key: str) -> _Context:
        """The rows of a table named ``key`` here: ``secondary.voltage`` inside ``secondary``."""
        if self.table is None:
            return _Context(self.source, key, None, "", self.errors)
        row = f"[{self.row}]" if self.row is not None else ""
        return _Context(self.source, f"{self.table}{row}.{self.prefix}{key}", None, "", self.errors)

    def row_context(self, label: str) -> _Context:
        return _Context(self.source, self.table, label, "", self.errors)


def coerce_case(data: Mapping[str, Any], source: str, root: Key = schema.CASE) -> dict[str, Any]:
    """Check every key of the case against the schema (``root``: an unbalanced case's is
    ``schema.UNBALANCED_CASE``) and fill defaults."""
    ctx = _Context(source)
    checked = _coerce_group(data, root, ctx)
    if ctx.errors:
        first, *others = ctx.errors
        first.also = others
        raise first
    if checked["mgflow"] != 1:
        raise CaseError(f"format version {checked['mgflow']!r} is not supported; write mgflow: 1", source, key="mgflow")
    return checked


def _coerce_group(data: Any, group: Key, ctx: _Context) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise CaseError(
            f"expected a mapping of keys, got {_describe(data)}",
            ctx.source,
            ctx.table,
            ctx.row,
            ctx.prefix.rstrip(".") or None,
        )
    allowed = {key.name: key for key in group.keys}
    for name in data:
        if name not in allowed:
            ctx.errors.append(ctx.error(str(name), _unknown_key_message(str(name), list(allowed))))
    result: dict[str, Any] = {}
    for name, key in allowed.items():
        value = data.get(name)
        result[name] = None if key.kind in (GROUP, ROWS) else key.default
        if value is None:
            if key.required:
                ctx.errors.append(ctx.error(name, f"required key missing ({key.doc})"))
            continue
        try:
            result[name] = _coerce_value(value, key, ctx)
        except CaseError as error:
            ctx.errors.append(error)
    return result


def _coerce_value(value: Any, key: Key, ctx: _Context) -> Any:
    if key.kind == GROUP:
        return _coerce_group(value, key, ctx.nested(key.name))
    if key.kind == ROWS:
        return _coerce_rows(value, key, ctx.table_context(key.name))
    if key.kind == NUMBER:
        return _number(value, key, ctx)
    if key.kind == STRING:
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise ctx.error(key.name, f"expected text, got {_describe(value)}")
        text = str(value)
        if key.choices and text not in key.choices:
            raise ctx.error(key.name, f"expected one of {', '.join(key.choices)}, got {text!r}")
        if key.name == "id" and not text.strip():
            raise ctx.error(key.name, "an id must not be empty")
        if key.name == "id" and "." in text:
            raise ctx.error(
                key.name, f"an id must not contain '.' (profile and scenario columns are <id>.<key>), got {text!r}"
            )
        return text
    if key.kind == STRING_LIST:
        if isinstance(value, str):
            value = [part.strip() for part in value.split(";") if part.strip()]
        if not isinstance(value, (list, tuple)) or not all(
            isinstance(v, (str, int)) and not isinstance(v, bool) for v in value
        ):
            raise ctx.error(key.name, f"expected a list of ids, got {_describe(value)}")
        return [str(v) for v in value]
    if key.kind == PAIR:
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise ctx.error(key.name, f"expected [low, high], got {_describe(value)}")
        low, high = (_number(v, key, ctx) for v in value)
        if low > high:
            raise ctx.error(key.name, f"low {low} is above high {high}")
        return [low, high]
    if key.kind == NUMBER_LIST:
        return _number_list(value, key, ctx)
    if key.kind == PHASE_NUMBER:
        if isinstance(value, Mapping):
            return {str(phase): _number(v, key, ctx) for phase, v in value.items()}
        return _number(value, key, ctx)
    if key.kind == FLAG:
        return _flag(value, key, ctx)
    raise KeyError(f"schema kind {key.kind!r} has no reader")


def _flag(value: Any, key: Key, ctx: _Context) -> bool:
    """true or false as YAML 1.2 writes them (any case; a CSV cell's text too), or a bool."""
    if isinstance(value, bool):
        return value
    text = value.strip().lower() if isinstance(value, str) else None
    if text not in ("true", "false"):
        raise ctx.error(key.name, f"expected true or false, got {_describe(value)}")
    return text == "true"


def _number_list(value: Any, key: Key, ctx: _Context) -> list[float]:
    """A list of numbers: as written, row lists flattened in order, or CSV text ``1 | 2 3``."""
    if isinstance(value, str):
        value = value.replace("|", " ").split()
    if not isinstance(value, (list, tuple)):
        raise ctx.error(key.name, f"expected a list of numbers, got {_describe(value)}")
    flat: list[Any] = []
    for item in value:
        flat.extend(item if isinstance(item, (list, tuple)) else [item])
    return [_number(v, key, ctx) for v in flat]


def _coerce_rows(value: Any, table: Key, ctx: _Context) -> list[dict[str, Any]]:
    if not isinstance(value, (list, tuple)):
        raise CaseError(f"expected a list of rows (or a CSV file name), got {_describe(value)}", ctx.source, ctx.table)
    written = _rows_as_written(value, table)
    if written is not None:
        return written
    rows = []
    for position, raw in enumerate(value, start=1):
        label = f"#{position}"
        if isinstance(raw, Mapping):
            for name in ("id", "bus"):
                if isinstance(raw.get(name), (str, int)) and table.sub(name) is not None:
                    label = str(raw[name])
                    break
        row_ctx = ctx.row_context(label)
        if not isinstance(raw, Mapping):
            raise CaseError(f"expected a mapping of keys, got {_describe(raw)}", ctx.source, ctx.table, label)
        rows.append(_coerce_group(raw, table, row_ctx))
    return rows


def _rows_as_written(rows: list[Any] | tuple[Any, ...], table: Key) -> list[dict[str, Any]] | None:
    """The table's rows coerced, when every row is a dict of known keys whose values are
    already what the reading makes of them (floats that pass their key's checks, text that
    does, None where the key's default is None): each row is then the defaults updated by
    the row, in the schema's order. Else None, and the rows are read one by one, which says
    what is wrong where (so no message is written twice). A MATPOWER case's tables are
    read here: its 70k buses cost a few array operations per column instead of a call per value."""
    if not all(type(raw) is dict for raw in rows):
        return None
    written: set[Any] = set().union(*rows)
    allowed = {key.name: key for key in table.keys}
    if not written.issubset(allowed):
        return None
    for key in table.keys:
        if key.required and key.name not in written:
            return None
    for name in written:
        values = _column(rows, name)
        if not _as_written(values, allowed[name], len(rows)):
            return None
    defaults = {key.name: None if key.kind in (GROUP, ROWS) else key.default for key in table.keys}
    return [{**defaults, **raw} for raw in rows]


def _column(rows: list[Any] | tuple[Any, ...], name: str) -> list[Any]:
    """The values of ``name`` in the rows that have it (a C loop where every row has it)."""
    try:
        return list(map(itemgetter(name), rows))
    except KeyError:
        return [raw[name] for raw in rows if name in raw]


def _as_written(values: list[Any], key: Key, count: int) -> bool:
    """Whether ``values`` (of ``count`` rows) are the key's values as ``_coerce_value``
    would give them, none refused."""
    given = [value for value in values if value is not None]
    if len(given) < len(values) and key.default is not None:
        return False  # an explicit None is replaced by the default
    if key.required and len(given) < count:
        return False
    if not given:
        return True
    types = set(map(type, given))
    if key.kind in (NUMBER, PHASE_NUMBER):
        return types == {float} and _plain_numbers(np.array(given, dtype=float), key.sign)
    if key.kind == STRING:
        if types != {str}:
            return False
        if key.choices and not set(given).issubset(key.choices):
            return False
        return key.name != "id" or all(text.strip() and "." not in text for text in given)
    return False


def _plain_numbers(numbers: NDArray[np.float64], sign: str) -> bool:
    """Whether every number passes ``_number``'s checks (finite, in range, its sign)."""
    size = np.abs(numbers)
    fine = np.isfinite(numbers) & (size <= MAX_MAGNITUDE) & ((size == 0.0) | (size >= 1.0 / MAX_MAGNITUDE))
    if sign == schema.POSITIVE:
        fine &= numbers > 0
    elif sign == schema.NONNEGATIVE:
        fine &= numbers >= 0
    return bool(fine.all())


def _number(value: Any, key: Key, ctx: _Context) -> float:
    number = parse_number(value)
    if number is None:
        shown = repr(value) if isinstance(value, (str, bool)) else _describe(value)
        raise ctx.error(key.name, f"expected a number{_unit(key)}, got {shown}")
    if not math.isfinite(number):
        raise ctx.error(key.name, f"expected a finite number{_unit(key)}, got {number}")
    if abs(number) > MAX_MAGNITUDE or 0.0 < abs(number) < 1.0 / MAX_MAGNITUDE:
        raise ctx.error(
            key.name,
            f"{number:.4g}{_unit(key)} is beyond any microgrid or power system "
            f"({1.0 / MAX_MAGNITUDE:g} <= |x| <= {MAX_MAGNITUDE:g}, or 0)",
        )
    if key.sign == schema.POSITIVE and number <= 0:
        raise ctx.error(key.name, f"must be > 0{_unit(key)}, got {number:g}")
    if key.sign == schema.NONNEGATIVE and number < 0:
        raise ctx.error(key.name, f"must be >= 0{_unit(key)}, got {number:g}")
    return number


# Past this (or below its inverse) a number is a typo or a sentinel (1e308 for "no
# limit"), and per-unit arithmetic on it would overflow or underflow: refused, so that no
# formulation meets an inf or a division by zero.
MAX_MAGNITUDE = 1e15

_DECIMAL = re.compile(r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?")
_NOT_FINITE = {"inf": math.inf, "infinity": math.inf, ".inf": math.inf, "nan": math.nan, ".nan": math.nan}


def parse_number(value: Any) -> float | None:
    """A number as written in YAML or CSV: decimal digits with an optional exponent (no
    '1_5', '0x10', '1:30'); inf and nan are read so that the message can say 'finite'."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if not isinstance(value, str):
        return None
    text = value.strip()
    if _DECIMAL.fullmatch(text):
        return float(text)
    sign = -1.0 if text.startswith("-") else 1.0
    special = _NOT_FINITE.get(text.lstrip("+-").lower())
    return None if special is None else sign * special


def _unit(key: Key) -> str:
    return f" in {key.unit}" if key.unit and key.unit != "1" else ""


def _describe(value: Any) -> str:
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    return f"{type(value).__name__} {value!r}"


def _unknown_key_message(name: str, allowed: list[str]) -> str:
    close = difflib.get_close_matches(name, allowed, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"unknown key{hint} (allowed: {', '.join(allowed)})"
