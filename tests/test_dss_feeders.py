"""The shipped OpenDSS feeders read as OpenDSS reads them: the same objects, the same bus
connections and node lists, the same property values (OpenDSS through dss-python, a second
implementation, compiled from the same files up to the same first Solve)."""

from __future__ import annotations

import math
import re

import pytest
from dss_opendss import ENTRY_SCRIPTS, engine, run_until_solve, windows_copy
from feeders import CASES

from mgflow.dss import DssObject, ShapeFile, read_dss
from mgflow.dss.classes import CLASSES

# Properties OpenDSS derives from others as it stores them (a source's short-circuit figures
# from each other, a load's PF from its kvar); their defaults are compared only where the script set them.
_DERIVED_DEFAULTS = {
    "Vsource": {"MVASC3", "MVASC1", "BasekV"},
    "Load": {"PF"},
    "Generator": {"PF"},
    "Reactor": {"kvar"},  # from its R and X where those are given
}
_PLURAL = {"kV": "kVs", "kVA": "kVAs", "Tap": "Taps", "%R": "%Rs", "Conn": "Conns"}


@pytest.fixture(scope="module", params=ENTRY_SCRIPTS)
def compiled(request, tmp_path_factory):
    """A feeder read by mgflow and by OpenDSS; module scope groups its tests to compile it once."""
    script = CASES / request.param
    folder = windows_copy(script.parent, tmp_path_factory.mktemp("opendss"))
    DSS = engine()
    run_until_solve(DSS, folder / script.name)
    return read_dss(script), DSS


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.split(r"[\s,\[\]\(\)\|\"']+", text) if x]


def _rows(text: str) -> list[list[float]]:
    return [_numbers(row) for row in text.strip().strip("[]").split("|") if _numbers(row)]


def _same(kind: str, mine: object, theirs: str) -> bool:
    if kind == "real":
        return math.isclose(float(mine), float(theirs), rel_tol=1e-12, abs_tol=1e-15)
    if kind == "int":
        return int(mine) == round(float(theirs))
    if kind == "bool":
        return bool(mine) == (theirs[:1].lower() in "yt")
    if kind == "reals":
        return len(_numbers(theirs)) >= len(mine) and all(
            math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-15) for a, b in zip(mine, _numbers(theirs), strict=False)
        )
    if kind == "matrix":
        rows = _rows(theirs)
        return all(
            math.isclose(mine[i][j], rows[i][j], rel_tol=1e-12, abs_tol=1e-15)
            for i in range(len(rows))
            for j in range(len(rows[i]))
        )
    if kind == "strs":
        return [s.lower() for s in mine] == [s.lower() for s in re.split(r"[\s,\[\]]+", theirs) if s][: len(mine)]
    return str(mine).lower() == theirs.strip().lower()


def _activate(DSS, obj: DssObject):
    DSS.ActiveCircuit.SetActiveClass(obj.cls)
    DSS.ActiveClass.Name = obj.name
    return DSS.ActiveCircuit.ActiveDSSElement


_SEQUENCE = {"R1", "X1", "R0", "X0", "C1", "C0"}
# Where one of these is set, the sequence impedances come from it, not from their defaults.
_SEQUENCE_SOURCES = {"LineCode", "Geometry", "Spacing", "Wires", "RMatrix", "XMatrix"}


def _derived(obj: DssObject) -> set[str]:
    derived = set(_DERIVED_DEFAULTS.get(obj.cls, ()))
    if obj.cls in ("Line", "LineCode") and _SEQUENCE_SOURCES & set(obj.props):
        derived |= _SEQUENCE
    if obj.cls == "Line" and obj.value("Phases") == 1:
        # A single-phase line uses its positive sequence alone; OpenDSS overwrites the zero
        # sequence with it whenever it recomputes the line (Calcvoltagebases does).
        derived |= {"R0", "X0", "C0"}
    return derived


def _checked_properties(obj: DssObject):
    spec = CLASSES[obj.cls.lower()]
    names = dict.fromkeys(obj.props)
    for prop in spec.defaults:
        if prop not in _derived(obj):
            names.setdefault(prop)
    for prop in names:
        value = obj.value(prop)
        if prop in _derived(obj) - set(_DERIVED_DEFAULTS.get(obj.cls, ())):
            continue
        if prop in ("Bus1", "Bus2", "Bus", "Like") or isinstance(value, ShapeFile) or value is None:
            continue
        yield prop, value


def test_feeder_objects_equal_opendss(compiled):
    circuit, DSS = compiled
    ours = {o.full_name.lower() for o in circuit.objects}
    theirs = _all_objects(DSS)
    # OpenDSS's built-in library (spectrum.default, loadshape.default, curves) counts only
    # where the script defines or edits one of its names.
    builtin = _builtin_objects()
    assert ours == theirs - (builtin - ours)
    assert circuit.name.lower() == DSS.ActiveCircuit.Name.lower()
    bases = list(DSS.ActiveCircuit.Settings.VoltageBases)
    assert list(circuit.voltage_bases_kv) == bases
    assert circuit.base_frequency_hz == DSS.ActiveCircuit.Solution.Frequency


def _all_objects(DSS) -> set[str]:
    names: set[str] = set()
    for cls in DSS.Classes:
        DSS.ActiveCircuit.SetActiveClass(cls)
        if DSS.ActiveClass.NumElements:
            names |= {f"{cls}.{n}".lower() for n in DSS.ActiveClass.AllNames}
    return names


_BUILTIN: set[str] = set()


def _builtin_objects() -> set[str]:
    if not _BUILTIN:
        DSS = engine()
        DSS.Text.Command = "new circuit.probe"
        _BUILTIN.update(_all_objects(DSS) - {"vsource.source"})
    return _BUILTIN


def test_feeder_bus_connections_and_enabled_equal_opendss(compiled):
    circuit, DSS = compiled
    checked = 0
    for obj in circuit.objects:
        kinds = CLASSES[obj.cls.lower()].kinds
        if "bus" not in (kinds.get("Bus1"), kinds.get("Bus")):
            continue
        DSS.ActiveCircuit.SetActiveElement(obj.full_name)
        assert obj.enabled == bool(DSS.ActiveCircuit.ActiveCktElement.Enabled), obj.full_name
        assert [str(b).lower() for b in obj.terminals] == [
            b.lower() for b in DSS.ActiveCircuit.ActiveCktElement.BusNames
        ], obj.full_name
        checked += 1
    assert checked > 0


def test_feeder_properties_equal_opendss(compiled):
    circuit, DSS = compiled
    checked = 0
    for obj in circuit.objects:
        spec = CLASSES[obj.cls.lower()]
        element = _activate(DSS, obj)
        for prop, value in _checked_properties(obj):
            kind = spec.kinds[prop]
            if spec.indexed is not None and prop in spec.indexed.defaults:
                if prop in _PLURAL:
                    kind = {"Conn": "strs"}.get(prop, "reals")
                    theirs = element.Properties(_PLURAL[prop]).Val
                    assert _same(kind, value, theirs), (obj.full_name, prop, value, theirs)
                else:
                    for i, v in enumerate(value):
                        if v == "":
                            continue  # Wire, CNCable and TSCable share one conductor name in OpenDSS
                        element.Properties(spec.indexed.index).Val = str(i + 1)
                        theirs = element.Properties(prop).Val
                        assert _same(kind, v, theirs), (obj.full_name, prop, i + 1, v, theirs)
                checked += 1
                continue
            theirs = element.Properties(prop).Val
            assert _same(kind, value, theirs), (obj.full_name, prop, value, theirs)
            checked += 1
    assert checked > 0
