"""The circuit an OpenDSS script describes: immutable, typed, every object with where it was
defined. Property values are Python values by kind: float, int, str, bool, BusSpec, ShapeFile,
tuples of those, and square matrices as tuples of row tuples."""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from mgflow.dss.classes import CLASSES, Value
from mgflow.errors import CaseError


@dataclass(frozen=True)
class BusSpec:
    """A terminal's connection: the bus and the nodes its conductors reach (``671.1.2.3``; no
    nodes written means OpenDSS's default 1, 2, 3, ... in phase order; 0 is ground)."""

    name: str
    nodes: tuple[int, ...] = ()

    def __str__(self) -> str:
        return ".".join([self.name, *(str(n) for n in self.nodes)])


@dataclass(frozen=True)
class ShapeFile:
    """A load shape's values kept in a file (``mult=(file=x.txt)``): the resolved path, and
    which of OpenDSS's file forms (file, sngfile, dblfile) names it. Not read here."""

    path: Path
    form: str


@dataclass(frozen=True)
class Where:
    file: Path
    line: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}"


@dataclass(frozen=True)
class Note:
    """A command kept out of the circuit (a report, a plot, a solution setting), where it is."""

    where: Where
    text: str


@dataclass(frozen=True)
class DssObject:
    """One OpenDSS object. ``props`` holds the properties the script set, under OpenDSS's
    canonical names and in the order they were last set (OpenDSS's meaning can depend on it:
    a load's last of kvar and PF wins); per-winding (per-conductor) properties are tuples, one
    value a winding. ``value`` falls back to OpenDSS's default where the reader knows it."""

    cls: str
    name: str
    props: Mapping[str, Value]
    defined: Where
    enabled: bool = True

    @property
    def full_name(self) -> str:
        return f"{self.cls}.{self.name}"

    @property
    def terminals(self) -> tuple[BusSpec, ...]:
        """The buses of the object's terminals in order (a transformer's windings; a shunt
        capacitor's second terminal is its first bus grounded, as OpenDSS defaults it)."""
        if "Bus" in self.props:
            buses = self.props["Bus"]
            assert isinstance(buses, tuple)
            bare = next((k for k, bus in enumerate(buses) if not isinstance(bus, BusSpec)), None)
            if bare is not None:
                message = f"winding {bare + 1} of its {len(buses)} has no bus (give one bus a winding: buses=[...])"
                raise CaseError(message, str(self.defined), self.cls, self.name, "Bus")
            return tuple(b for b in buses if isinstance(b, BusSpec))
        return tuple(b for p in ("Bus1", "Bus2") if isinstance(b := self.props.get(p), BusSpec))

    def value(self, prop: str) -> Value:
        """The property's value, set or default; KeyError where neither is known."""
        spec = CLASSES[self.cls.lower()]
        canonical = _canonical(spec.name, prop)
        if canonical in self.props:
            return self.props[canonical]
        if canonical in spec.defaults:
            return spec.defaults[canonical]
        raise KeyError(f"{self.full_name}.{prop}")


@functools.lru_cache(maxsize=4096)
def _canonical(cls: str, prop: str) -> str:
    """The canonical name a property name, abbreviation or synonym means in a class: resolved once
    per (class, name) as written (DssClass.resolve scans the class's names, dozens a call)."""
    spec = CLASSES[cls.lower()]
    canonical = spec.resolve(prop) or prop
    return spec.synonyms.get(canonical, canonical)


def _key(cls: str, name: str) -> str:
    return f"{cls.lower()}.{name.lower()}"


@dataclass(frozen=True)
class DssCircuit:
    """The circuit at the script's first Solve (or its end). ``objects`` in definition order;
    look one up with ``get`` (case-insensitive, as OpenDSS names are)."""

    name: str
    source: Path
    base_frequency_hz: float
    voltage_bases_kv: tuple[float, ...]
    earth_model: str  # carson, fullcarson or deri
    calc_voltage_bases: bool
    objects: tuple[DssObject, ...]
    options: Mapping[str, str]  # every Set option, canonical name -> its text
    notes: tuple[Note, ...]
    _index: Mapping[str, DssObject] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_index", MappingProxyType({_key(o.cls, o.name): o for o in self.objects}))

    def get(self, cls: str, name: str) -> DssObject:
        return self._index[_key(cls, name)]

    def find(self, full_name: str) -> DssObject | None:
        cls, _, name = full_name.partition(".")
        return self._index.get(_key(cls, name))

    def of_class(self, cls: str) -> tuple[DssObject, ...]:
        low = cls.lower()
        return tuple(o for o in self.objects if o.cls.lower() == low)

    @property
    def vsource(self) -> DssObject:
        """The circuit's source, OpenDSS's Vsource.source."""
        return self.get("Vsource", "source")
