"""The case as written: an immutable, validated record of the case file."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType
from typing import Any

from mgflow.errors import CaseError

Row = Mapping[str, Any]


def freeze(value: Any) -> Any:
    """Deep read-only copy: dicts become mapping proxies, lists become tuples."""
    if isinstance(value, Mapping):
        return MappingProxyType({k: freeze(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return tuple(freeze(v) for v in value)
    return value


def thaw(value: Any) -> Any:
    """Plain dicts and lists again, for writing or editing a copy."""
    if isinstance(value, Mapping):
        return {k: thaw(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [thaw(v) for v in value]
    return value


def _prune(value: Any) -> Any:
    """Drop absent (None) keys so that a written case reads back the same."""
    if isinstance(value, Mapping):
        return {k: _prune(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_prune(v) for v in value]
    return value


# Keys whose value is a power drawn by a load: a negative value set by a profile, a
# scenario or a sweep is a typo, not a generator (a case file may still hold one).
_NON_NEGATIVE = {("loads", "p_kw"), ("loads", "q_kvar")}


def value_problem(table: str, key: str, value: float) -> str | None:
    """Why a value set on a case's element (profile, scenario, with_values) is refused."""
    if (table, key) in _NON_NEGATIVE and value < 0:
        return f"a load cannot be negative, got {value:g}"
    return None


@dataclass(frozen=True)
class Case:
    """A validated case. Build it with ``mgflow.load_case`` or ``Case.from_dict``."""

    data: Row
    source: str = "<memory>"
    notes: tuple[str, ...] = ()  # what an import left out or changed

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<memory>") -> Case:
        from mgflow.case.reader import coerce_case
        from mgflow.case.validate import validate

        checked = coerce_case(data, source)
        validate(checked, source)
        return cls(freeze(checked), source)

    @cached_property
    def islands(self) -> list[list[str]]:
        """Bus ids of each connected part of the network (computed once per case)."""
        from mgflow.case.validate import islands

        return islands(self.data)

    @property
    def name(self) -> str:
        return str(self.data["name"])

    @property
    def base(self) -> Row:
        base: Row = self.data["base"]
        return base

    @property
    def omega_nom_rad_s(self) -> float:
        return 2.0 * math.pi * float(self.base["f_hz"])

    def table(self, name: str) -> tuple[Row, ...]:
        rows = self.data.get(name)
        return tuple(rows) if rows else ()

    @property
    def buses(self) -> tuple[Row, ...]:
        return self.table("buses")

    @property
    def lines(self) -> tuple[Row, ...]:
        return self.table("lines")

    @property
    def loads(self) -> tuple[Row, ...]:
        return self.table("loads")

    @property
    def sources(self) -> tuple[Row, ...]:
        return self.table("sources")

    @property
    def dgs(self) -> tuple[Row, ...]:
        return self.table("dgs")

    @property
    def secondary(self) -> Row | None:
        return self.data.get("secondary")

    @property
    def opf(self) -> Row | None:
        return self.data.get("opf")

    @cached_property
    def opf_settings(self) -> dict[str, Any]:
        """The opf group as the EOPF reads it: the schema's defaults wherever the case is
        silent (weights 1 and 1, v_ref_pu 1), the PCC buses every bus unless given."""
        from mgflow.case import schema

        settings: dict[str, Any] = schema.OPF.filled(self.opf)
        given = settings.get("pcc")
        settings["pcc"] = list(given) if isinstance(given, (list, tuple)) and given else [b["id"] for b in self.buses]
        return settings

    def to_dict(self) -> dict[str, Any]:
        """The case as plain YAML-ready data (defaults filled in, absent keys left out)."""
        result: dict[str, Any] = _prune(thaw(self.data))
        return result

    def with_values(self, values: Iterable[tuple[str, str, Any]]) -> Case:
        """A new case with ``(element id, key, value)`` set, validated again."""
        data = thaw(self.data)
        index = {
            row["id"]: (table, row)
            for table in ("buses", "lines", "loads", "sources", "dgs")
            for row in data.get(table) or []
        }
        for element_id, key, value in values:
            if element_id not in index:
                raise CaseError(f"no element with id {element_id!r}", self.source, key=key)
            table, target = index[element_id]
            problem = value_problem(table, key, value) if isinstance(value, (int, float)) else None
            if problem:
                raise CaseError(problem, self.source, table, element_id, key)
            *groups, last = key.split(".")
            for group in groups:
                if target.get(group) is None:
                    target[group] = {}
                target = target[group]
            target[last] = value
        return Case.from_dict(_prune(data), self.source)
