"""The case as written: an immutable, validated record of the case file."""

from __future__ import annotations

import math
import os
import weakref
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any, TypeVar

from mgflow.errors import CaseError

Row = Mapping[str, Any]
T = TypeVar("T")


# Values that are immutable as they are: taken by an exact type test, which is a tenth of
# the abstract Mapping check's cost (a 70k-bus case holds a million of them).
_ATOMS = frozenset({str, float, int, bool, type(None)})


def freeze(value: Any) -> Any:
    """Deep read-only copy: dicts become mapping proxies, lists become tuples."""
    if type(value) in _ATOMS:
        return value
    if isinstance(value, Mapping):
        return MappingProxyType({k: v if type(v) in _ATOMS else freeze(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return tuple(v if type(v) in _ATOMS else freeze(v) for v in value)
    return value


def _seal(checked: dict[str, Any]) -> Row:
    """``freeze(checked)`` without copying its dicts: ``coerce_case``'s result is built of
    dicts of its own that nothing else holds, so each is wrapped where it is (a 70k-bus
    case's 200k rows are not copied a second time)."""
    if _ATOMS.issuperset(map(type, checked.values())):  # a row of numbers and text: most of them
        return MappingProxyType(checked)
    for name, value in checked.items():
        if type(value) is dict:
            checked[name] = _seal(value)
        elif type(value) is list and all(type(row) is dict for row in value):
            checked[name] = tuple(_seal(row) for row in value)
        elif type(value) not in _ATOMS:
            checked[name] = freeze(value)
    return MappingProxyType(checked)


def thaw(value: Any) -> Any:
    """Plain dicts and lists again, for writing or editing a copy (atoms by the exact type
    test, as in ``freeze``: splitting a 70k-bus case into its islands thaws it whole)."""
    if type(value) is MappingProxyType or isinstance(value, Mapping):
        return {k: v if type(v) in _ATOMS else thaw(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [v if type(v) in _ATOMS else thaw(v) for v in value]
    return value


def _prune(value: Any) -> Any:
    """Drop absent (None) keys so that a written case reads back the same."""
    if type(value) in (dict, MappingProxyType) or isinstance(value, Mapping):
        return {k: v if type(v) in _ATOMS else _prune(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [v if type(v) in _ATOMS else _prune(v) for v in value]
    return value


# Keys whose value is a power drawn by a load: a negative value set by a profile, a
# scenario or a sweep is a typo, not a generator (a case file may still hold one).
_NON_NEGATIVE = {("loads", "p_kw"), ("loads", "q_kvar")}


def value_problem(table: str, key: str, value: float) -> str | None:
    """Why a value set on a case's element (profile, scenario, with_values) is refused."""
    if (table, key) in _NON_NEGATIVE and value < 0:
        return f"a load cannot be negative, got {value:g}"
    return None


def split_name(name: str, ids: Iterable[str]) -> tuple[str, str]:
    """(element id, key) of a ``<id>.<key>`` name (a profile's column, a key of
    ``with_values``); the key may be nested (``DG1.feeder.r_ohm``) and an id may hold dots
    itself: the longest id the name starts with wins, else the text before the first dot."""
    known = [element for element in ids if name.startswith(f"{element}.")]
    if known:
        element = max(known, key=len)
        return element, name[len(element) + 1 :]
    element, _, key = name.partition(".")
    return element, key


_WITH_VALUES_TAKES = (
    "with_values takes (element id, key, value) triples, e.g. [('DG1', 'kp', 2e-5)], or a mapping "
    "{'<id>.<key>': value}, e.g. {'DG1.kp': 2e-5, 'DG1.feeder.r_ohm': 0.2} (the base: with_base)"
)


@dataclass(frozen=True, repr=False)
class Case:
    """A validated case. Build it with ``mgflow.load_case`` or ``Case.from_dict``;
    ``print(case)`` gives its name, size and base."""

    data: Row
    source: str = "<memory>"
    notes: tuple[str, ...] = ()  # what an import left out or changed

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<memory>") -> Case:
        from mgflow.case.reader import coerce_case
        from mgflow.case.validate import validate
        from mgflow.unbalanced.allocation import collector_paused

        # a case's rows hold no reference cycles: the collector's passes over them while they
        # are made were a quarter of a 70k-bus case's read
        with collector_paused():
            checked = coerce_case(data, source)
            validate(checked, source)
            return cls(_seal(checked), source)

    @cached_property
    def islands(self) -> list[list[str]]:
        """Bus ids of each connected part of the network (computed once per case)."""
        from mgflow.case.validate import islands

        return islands(self.data)

    def derived(self, key: str, compute: Callable[[Case], T]) -> T:
        """``compute(case)``, once per case and kept with it (a case never changes): what a
        study compiles from the case and takes again at its next call on the same case
        (the power flow's equations, ``mgflow.pf.solve``).

        ``compute`` is given a twin of the case (every field the same) that points back to
        it by a weak reference only: what a value holds of its case (a compiled network
        keeps its case) then leads back to no memo, so a dropped case is freed by its
        reference count at once, not at the cyclic collector's next pass. A twin takes its
        case's values while the case lives, and keeps its own after."""
        origin: weakref.ref[Case] | None = self.__dict__.get("_origin")
        owner = origin() if origin is not None else None
        if owner is not None:
            return owner.derived(key, compute)
        memo: dict[str, Any] = self.__dict__.setdefault("_derived", {})
        if key not in memo:
            memo[key] = compute(self._twin())
        value: T = memo[key]
        return value

    def _twin(self) -> Case:
        twin = replace(self)
        twin.__dict__["_origin"] = weakref.ref(self)
        for computed in ("islands", "opf_settings"):  # cached properties, not computed twice
            if computed in self.__dict__:
                twin.__dict__[computed] = self.__dict__[computed]
        return twin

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

    def __str__(self) -> str:
        counts = ", ".join(
            f"{len(self.table(table))} {what}"
            for table, what in (("buses", "buses"), ("lines", "lines"), ("loads", "loads"), ("dgs", "units"))
        )
        if self.sources:
            counts += f", {len(self.sources)} sources"
        return f"{self.name or 'case'} ({self.source}): {counts}; base {describe_base(self.base)}"

    def __repr__(self) -> str:
        return f"<Case {self}>"

    def with_base(self, **values: float) -> Case:
        """A new case with these keys of ``base`` replaced (``with_base(f_hz=60)``: a
        MATPOWER file, which carries no frequency, is read at 50 Hz), validated again."""
        data = thaw(self.data)
        data["base"] = {**data["base"], **values}
        return self.edited(data)

    def with_values(self, values: Iterable[tuple[str, str, Any]] | Mapping[str, Any]) -> Case:
        """A new case with each element's key set, validated again: ``values`` is
        ``(element id, key, value)`` triples or a mapping ``{"<id>.<key>": value}`` (the
        names of a profile's columns, ``"DG1.feeder.r_ohm"`` for a nested key)."""
        data = thaw(self.data)
        index = {
            row["id"]: (table, row)
            for table in ("buses", "lines", "loads", "sources", "dgs")
            for row in data.get(table) or []
        }
        for element_id, key, value in _triples(values, index):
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
        return self.edited(data)

    def edited(self, data: Mapping[str, Any]) -> Case:
        """The case of ``data``, an edited copy of this one's (``to_dict`` or ``thaw``),
        validated again, with every other field of this case (its source, its notes): each
        case made from a case is made here, so that none of them loses what the case says
        besides its data."""
        return replace(self, data=Case.from_dict(_prune(data), self.source).data)


def _triples(values: Any, ids: Iterable[str]) -> list[tuple[str, str, Any]]:
    """``with_values``'s argument as triples; any other shape is refused saying what it takes."""
    if isinstance(values, Mapping):
        if not all(isinstance(name, str) for name in values):
            raise TypeError(_WITH_VALUES_TAKES)
        known = list(ids)
        return [(*split_name(name, known), value) for name, value in values.items()]
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise TypeError(_WITH_VALUES_TAKES)
    triples = list(values)
    for item in triples:
        if not isinstance(item, (tuple, list)) or len(item) != 3 or not all(isinstance(x, str) for x in item[:2]):
            raise TypeError(f"{_WITH_VALUES_TAKES}; got {item!r}")
    return [(str(a), str(b), c) for a, b, c in triples]


def describe_base(base: Row) -> str:
    """The base as a reader says it: kVA or MVA by its size, the voltage, f*."""
    s_kva = float(base["s_kva"])
    power = f"{s_kva / 1e3:g} MVA" if s_kva >= MVA_SIZED_KVA else f"{s_kva:g} kVA"
    voltage = f", {float(base['v_kv']):g} kV" if base.get("v_kv") is not None else ""
    return f"{power}{voltage}, f* {float(base['f_hz']):g} Hz"


# A base from 1 MVA up is read in MW, Mvar and MVA (a MATPOWER file's baseMVA, a
# distribution network's), a smaller one in kW.
MVA_SIZED_KVA = 1e3

CaseLike = Case | str | os.PathLike[str]


def as_case(case: CaseLike) -> Case:
    """A case, or the case a path names (YAML or MATPOWER), for the API's entry points."""
    if isinstance(case, Case):
        return case
    if isinstance(case, (str, os.PathLike)):
        from mgflow.case.reader import load_case

        return load_case(Path(case))
    raise TypeError(f"expected a Case or the path of a case file, got {type(case).__name__}")
