"""Reading an OpenDSS object's values as the element models want them, and its terminals' nodes.

OpenDSS connects a terminal's conductors to the nodes its bus name lists (``671.1.2.3``). Its
default is 1, 2, ... for the phase conductors and the earth (node 0) for the others (a wye
winding's or a wye load's neutral: grounded unless written), and the nodes a bus names replace
the first of those defaults: a three-phase switch on ``bus.2`` has its conductors on nodes 2, 2, 3
(as the 8500-node feeder's switches are, and OpenDSS reports their node 3). Bus names are
lower-case, as OpenDSS reports them.
"""

from __future__ import annotations

from collections.abc import Collection
from functools import cache, lru_cache

from mgflow.dss import BusSpec, DssObject
from mgflow.dss.classes import CLASSES, DssClass, Value
from mgflow.errors import CaseError
from mgflow.phase.transforms import unit_voltage_v as phase_unit_voltage_v
from mgflow.unbalanced.circuit import Terminal

# OpenDSS's length units in metres (LineUnits.pas); "none" converts to nothing.
METRES_PER_UNIT = {"mi": 1609.344, "kft": 304.8, "km": 1000.0, "m": 1.0, "ft": 0.3048, "in": 0.0254}
METRES_PER_UNIT.update({"cm": 0.01, "mm": 0.001})


def units_ratio(from_units: str, to_units: str) -> float:
    """OpenDSS's ConvertLineUnits: how many ``to_units`` one ``from_units`` is; 1 where either is none."""
    if from_units == "none" or to_units == "none":
        return 1.0
    return METRES_PER_UNIT[from_units] / METRES_PER_UNIT[to_units]


def value_of(obj: DssObject, prop: str) -> Value:
    """``obj.value(prop)`` for a canonical property name, looked up directly (``DssObject.value``
    resolves abbreviations first, which costs more than the whole element model here)."""
    if prop in obj.props:
        return obj.props[prop]
    spec = _spec(obj.cls)
    if prop in spec.defaults:
        return spec.defaults[prop]
    if prop in spec.kinds:
        raise KeyError(f"{obj.full_name}.{prop}")  # canonical, unset, no default known
    return obj.value(prop)


@cache
def _spec(cls: str) -> DssClass:
    """A class's spec by its name as written (a few spellings each): no lower() per value read."""
    return CLASSES[cls.lower()]


def unmapped(obj: DssObject, what: str, key: str | None = None) -> CaseError:
    """The error for an object the phase network does not model: its file and line, class,
    name and the property that makes it so."""
    return CaseError(f"{obj.full_name}: {what}", str(obj.defined), obj.cls, obj.name, key)


def unit_voltage_v(kv: float, n_phases: int, conn: str) -> float:
    """The voltage across one unit of a load, generator or winding (OpenDSS's VBase): kV / sqrt 3
    for a wye of 2 or 3 phases, else kV (line to line for delta)."""
    return phase_unit_voltage_v(kv, n_phases, conn == "wye")


def real(obj: DssObject, prop: str, default: float | None = None) -> float:
    """A real property, set or OpenDSS's default (``default`` where the reader knows none)."""
    props = obj.props
    try:
        value = props[prop] if prop in props else value_of(obj, prop)  # the set ones without a call
    except KeyError:
        if default is None:
            raise
        return default
    assert isinstance(value, (int, float)), (obj.full_name, prop, value)
    return float(value)


def positive(obj: DssObject, prop: str, value: float | None = None, what: str = "") -> float:
    """A rating or length that the element's law divides by or scales with (a kV, kVA, basekV,
    a line's length): ``value`` (the property's own by default) if above zero, else the
    CaseError naming it. OpenDSS reads zero and negative ones and divides by them."""
    found = real(obj, prop) if value is None else value
    if not found > 0.0:
        raise unmapped(obj, f"{what or prop} = {found:g}: it must be positive", prop)
    return found


def integer(obj: DssObject, prop: str) -> int:
    value = value_of(obj, prop)
    assert isinstance(value, int), (obj.full_name, prop, value)
    return value


def text(obj: DssObject, prop: str, default: str = "") -> str:
    try:
        value = value_of(obj, prop)
    except KeyError:
        return default
    return str(value)


def reals(obj: DssObject, prop: str) -> tuple[float, ...]:
    value = value_of(obj, prop)
    if isinstance(value, (int, float)):
        return (float(value),)
    assert isinstance(value, tuple), (obj.full_name, prop, value)
    return tuple(float(x) for x in value)  # type: ignore[arg-type]


def last_set(obj: DssObject, props: Collection[str]) -> str | None:
    """Of ``props``, the one the script set last (OpenDSS's meaning follows the order)."""
    found = None
    for prop in obj.props:
        if prop in props:
            found = prop
    return found


def conductors(bus: BusSpec, n_conductors: int, n_phases: int) -> list[int]:
    """The node number of each of a terminal's conductors (0: the earth)."""
    default = [k + 1 if k < n_phases else 0 for k in range(n_conductors)]
    given = list(bus.nodes[:n_conductors])
    return given + default[len(given) :]


@lru_cache(maxsize=1 << 16)
def terminal(bus: BusSpec, n_conductors: int, n_phases: int) -> Terminal:
    """A terminal's bus (lower-case) and the node number of each of its conductors (kept: a
    feeder's lines meet at its buses, each bus spelled alike by several elements)."""
    return Terminal(bus.name.lower(), tuple(conductors(bus, n_conductors, n_phases)))


def bus_of(obj: DssObject, prop: str) -> BusSpec:
    value = value_of(obj, prop)
    assert isinstance(value, BusSpec), (obj.full_name, prop, value)
    return value
