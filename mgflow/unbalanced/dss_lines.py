"""OpenDSS lines as phase elements: by linecode, by their own matrices or sequence data, by
geometry and wire data, and switches (OpenDSS's Line.pas, LineCode.pas, ConductorData.pas).

Length units follow Line.pas: a line's impedances are per unit of whatever length unit they were
given in, and its length is divided by ``FUnitsConvert`` to be in that unit. With a linecode,
``FUnitsConvert`` is ConvertLineUnits(linecode's units, line's units) (1 where either is none);
impedances written on the line itself reset the line's units to none (the reader carries that),
so they are per unit of its length as written. A geometry's impedances are per metre, and the
line's length is in its own units (none: metres). The earth-return terms Rg, Xg are per the
impedances' own unit, as OpenDSS applies them.
"""

from __future__ import annotations

import math

import numpy as np

from mgflow.dss import DssCircuit, DssObject
from mgflow.phase import (
    EarthModel,
    EarthReturn,
    LineGeometry,
    LineMatrices,
    WireData,
    kron_line_matrices,
    sequence_line_matrices,
)
from mgflow.phase.lines import LineSequence
from mgflow.phase.transforms import CMatrix, symmetric_from_sequence
from mgflow.unbalanced.dss_values import (
    METRES_PER_UNIT,
    integer,
    last_set,
    real,
    reals,
    text,
    units_ratio,
    unmapped,
    value_of,
)

_SEQUENCE = ("R1", "X1", "R0", "X0", "C1", "C0", "B1", "B0")
_MATRICES = ("RMatrix", "XMatrix", "CMatrix")
# (a switch is its sequence data: the reader writes OpenDSS's stub after switch=yes)
_FORMS = frozenset(("LineCode", "Geometry", "Spacing", "Wires", *_SEQUENCE, *_MATRICES))  # a line's forms


def _matrix(obj: DssObject, prop: str) -> np.ndarray:
    value = value_of(obj, prop)
    return np.array(value, dtype=float)


def _sequence_c_nf(obj: DssObject, f_base_hz: float) -> tuple[float, float]:
    """C1, C0 (nF per unit), from B1, B0 (micro-siemens per unit) where those were set last."""
    c = []
    for c_prop, b_prop in (("C1", "B1"), ("C0", "B0")):
        if last_set(obj, (c_prop, b_prop)) == b_prop:
            c.append(real(obj, b_prop) * 1e3 / (2.0 * math.pi * f_base_hz))
        else:
            c.append(real(obj, c_prop))
    return c[0], c[1]


def _per_unit_matrices(obj: DssObject, n: int, f_base_hz: float) -> tuple[CMatrix, np.ndarray]:
    """Z (ohm) and C (nF) per unit of length of a linecode or line: its matrices where they were
    set after its sequence data (a matrix not given: its sequence data's), else the matrices of
    its sequence data (for a single phase: Z1, C1)."""
    matrices = last_set(obj, _SEQUENCE + _MATRICES) in _MATRICES
    if matrices and "RMatrix" in obj.props and "XMatrix" in obj.props:
        z = _matrix(obj, "RMatrix") + 1j * _matrix(obj, "XMatrix")
    else:
        z1, z0 = complex(real(obj, "R1"), real(obj, "X1")), complex(real(obj, "R0"), real(obj, "X0"))
        z = symmetric_from_sequence(z1, z0, n)
        if matrices:
            z = (_matrix(obj, "RMatrix") if "RMatrix" in obj.props else z.real) + 1j * (
                _matrix(obj, "XMatrix") if "XMatrix" in obj.props else z.imag
            )
    if matrices and "CMatrix" in obj.props:
        c = _matrix(obj, "CMatrix")
    else:
        c1, c0 = _sequence_c_nf(obj, f_base_hz)
        c = symmetric_from_sequence(complex(c1), complex(c0), n).real
    return np.asarray(z, dtype=complex), np.asarray(c, dtype=float)


def _earth(obj: DssObject, f_base_hz: float) -> EarthReturn:
    """The earth-return terms as OpenDSS holds them (per unit of the impedances' length unit)."""
    return EarthReturn(real(obj, "Rg", 0.01805), real(obj, "Xg", 0.155081), real(obj, "rho", 100.0))


# A linecode's matrices per unit of its length (Kron-reduced where it says so), by its name and
# base frequency: lines that share a linecode share them (a feeder has few linecodes, many lines).
LineCodes = dict[tuple[str, float], LineMatrices]


def _per_unit_linecode(code: DssObject, f_base_hz: float) -> LineMatrices:
    n = integer(code, "NPhases")
    z, c = _per_unit_matrices(code, n, f_base_hz)
    m = LineMatrices(z.real, z.imag, c, 1.0, f_base_hz, _earth(code, f_base_hz))
    if code.props.get("Kron") is True and n > 1:
        neutral = int(real(code, "Neutral", float(n))) - 1
        m = kron_line_matrices(m, neutral)
    return m


def _linecode_matrices(line: DssObject, code: DssObject, f_base_hz: float, codes: LineCodes) -> LineMatrices:
    key = (code.name.lower(), f_base_hz)
    if key not in codes:
        codes[key] = _per_unit_linecode(code, f_base_hz)
    length = real(line, "Length") / units_ratio(text(code, "Units", "none"), text(line, "Units", "none"))
    m = codes[key]  # built field by field: dataclasses.replace costs more than the rest of the line
    return LineMatrices(m.r_ohm_per_km, m.x_ohm_per_km, m.c_nf_per_km, length, m.base_frequency_hz, m.earth)


def _own_matrices(line: DssObject, f_base_hz: float) -> LineMatrices:
    n = integer(line, "Phases")
    if last_set(line, _SEQUENCE + _MATRICES) in _MATRICES:
        z, c = _per_unit_matrices(line, n, f_base_hz)
        return LineMatrices(z.real, z.imag, c, real(line, "Length"), f_base_hz, _earth(line, f_base_hz))
    # the default C1, C0 are per unit of the line's length whatever its units (DSS C-API 0.14's
    # Line.pas no longer rescales them from kft, as OpenDSS's older Line.pas did): checked on its Yprim
    c1, c0 = _sequence_c_nf(line, f_base_hz)
    s = LineSequence(
        real(line, "R1"), real(line, "X1"), real(line, "R0"), real(line, "X0"), c1, c0,
        real(line, "Length"), n, f_base_hz, _earth(line, f_base_hz),
    )  # fmt: skip
    return sequence_line_matrices(s)


def _metres(value: float, units: str) -> float:
    return value * METRES_PER_UNIT.get(units, 1.0)


def _wire(circuit: DssCircuit, name: str) -> WireData:
    w = circuit.get("WireData", name)
    r_units, gmr_units, rad_units = (text(w, p, "none") for p in ("RUnits", "GMRUnits", "RadUnits"))
    radius = None
    if "Radius" in w.props or "Diam" in w.props:
        radius = real(w, "Radius") if last_set(w, ("Radius", "Diam")) == "Radius" else real(w, "Diam") / 2.0
        radius = _metres(radius, rad_units)
    gmr = _metres(real(w, "GMRAC"), gmr_units) if "GMRAC" in w.props else None
    per_km = 1000.0 / METRES_PER_UNIT.get(r_units, 1.0)
    rdc = real(w, "RDC") * per_km if "RDC" in w.props else None
    rac = real(w, "RAC") * per_km if "RAC" in w.props else None
    cap = _metres(real(w, "CapRadius"), rad_units) if "CapRadius" in w.props else None
    return WireData.completed(gmr_m=gmr, radius_m=radius, rdc_ohm_per_km=rdc, rac_ohm_per_km=rac, capradius_m=cap)


def _line_length_km(line: DssObject) -> float:
    """A geometry's line length: in the line's units, metres where it has none."""
    return _metres(real(line, "Length"), text(line, "Units", "none")) / 1000.0


def _earth_model(line: DssObject, circuit: DssCircuit) -> EarthModel:
    return EarthModel(text(line, "EarthModel", circuit.earth_model).lower())


# LineGeometry.pas marks its line constants stale (DataChanged) on these, not on Reduce
_GEOMETRY_DATA = frozenset(
    ("NConds", "Wire", "X", "H", "Units", "Spacing", "Wires", "CNCable", "CNCables", "TSCable", "TSCables")
)


def _refuse_stale_reduce(g: DssObject, circuit: DssCircuit) -> None:
    """OpenDSS 0.14 computes a geometry's line constants as ``like=`` copies it, and ``reduce``
    written after does not make them stale: unless a conductor is written after the like, the
    line takes them unreduced (the phases' block of the inverse of the full Z is still the
    reduced one's inverse, but Line.pas reads the first nphases^2 values of the full shunt
    matrix by columns as if it were nphases x nphases: a misaligned shunt) or, for reduce=no
    after a reduced one, reads past the reduced matrices. Refused with that cause."""
    after = list(g.props)[list(g.props).index("Like") + 1 :] if "Like" in g.props else []
    if "Reduce" not in after or any(p in _GEOMETRY_DATA for p in after):
        return
    source = circuit.get("LineGeometry", text(g, "Like"))
    if bool(g.props["Reduce"]) != bool(source.props.get("Reduce", False)):
        raise unmapped(
            g,
            f"reduce= written after like={source.name} is not applied by OpenDSS (its line constants were "
            "computed at the like; it reads them unreduced, its shunt misaligned): write reduce on "
            f"{source.full_name} or write the conductors after the like",
            "Reduce",
        )


def _geometry(line: DssObject, circuit: DssCircuit) -> LineGeometry:
    g = circuit.get("LineGeometry", text(line, "Geometry"))
    _refuse_stale_reduce(g, circuit)
    n = integer(g, "NConds")
    units = g.props.get("Units", ("none",) * n)
    assert isinstance(units, tuple)
    x = tuple(_metres(float(v), str(u)) for v, u in zip(value_of(g, "X"), units, strict=True))  # type: ignore[call-overload]
    h = tuple(_metres(float(v), str(u)) for v, u in zip(value_of(g, "H"), units, strict=True))  # type: ignore[call-overload]
    wires = tuple(_wire(circuit, str(w)) for w in value_of(g, "Wire"))  # type: ignore[attr-defined]
    _refuse_coincident(line, g, x, h)
    return LineGeometry(
        wires, x, h, integer(g, "NPhases"), _line_length_km(line), real(line, "rho", 100.0),
        earth_model_computed(line, circuit), bool(g.props.get("Reduce", False)),
    )  # fmt: skip


def _refuse_coincident(line: DssObject, placed: DssObject, x_m: tuple[float, ...], h_m: tuple[float, ...]) -> None:
    """Two conductors at one place have no distance between them: their mutual term is the
    log of zero (OpenDSS reads it and divides by zero)."""
    places = list(zip(x_m, h_m, strict=True))
    same = next(((i, j) for j in range(len(places)) for i in range(j) if places[i] == places[j]), None)
    if same is not None:
        i, j = same
        where = f"{placed.full_name} ({placed.defined})"
        raise unmapped(line, f"conductors {i + 1} and {j + 1} of {where} are at the same place", "X")


def _spacing_units(spacing: DssObject) -> str:
    """LineSpacing.pas: its units (feet unless written), reset to feet by a later NConds."""
    order = [p for p in spacing.props if p in ("Units", "NConds")]
    return text(spacing, "Units") if order and order[-1] == "Units" else "ft"


def _spacing(line: DssObject, circuit: DssCircuit) -> LineGeometry:
    """A line by LineSpacing and wires (Line.pas's FMakeZFromSpacing): a geometry of the spacing's
    positions, all in its units, with the line's wires; it always Kron-reduces the conductors
    beyond the phases (LineGeometry.pas's LoadSpacingAndWires)."""
    key = next((p for p in ("CNCables", "TSCables") if p in line.props), None)
    if key is not None:
        raise unmapped(line, "lines by spacing with cables (CNCables, TSCables) are not mapped", key)
    order = [p for p in line.props if p in ("Spacing", "Wires")]
    if order != ["Spacing", "Wires"]:  # Line.pas takes wires only once it has the spacing
        raise unmapped(line, "a line by spacing needs its spacing, then its wires", "Wires")
    spacing = circuit.get("LineSpacing", text(line, "Spacing"))
    n, n_phases = (int(spacing.props.get(p, 3)) for p in ("NConds", "NPhases"))  # type: ignore[call-overload]
    x, h = (reals(spacing, p) if p in spacing.props else () for p in ("X", "H"))
    names = value_of(line, "Wires")
    assert isinstance(names, tuple), names
    if not len(x) == len(h) == len(names) == n:
        what = f"LineSpacing.{spacing.name} has {n} conductors: X, H and the wires need one each"
        raise unmapped(line, what, "Wires")
    units = _spacing_units(spacing)
    _refuse_coincident(
        line, spacing, tuple(_metres(float(v), units) for v in x), tuple(_metres(float(v), units) for v in h)
    )
    return LineGeometry(
        tuple(_wire(circuit, str(w)) for w in names), tuple(_metres(float(v), units) for v in x),
        tuple(_metres(float(v), units) for v in h), n_phases, _line_length_km(line), real(line, "rho", 100.0),
        earth_model_computed(line, circuit), n > n_phases,
    )  # fmt: skip


def _line_mode(line: DssObject) -> str | None:
    """Which of its forms defines the line: the one set last (Line.pas kills the others)."""
    return last_set(line, _FORMS)


def _earth_models_computed(circuit: DssCircuit) -> dict[str, EarthModel]:
    """The earth model OpenDSS 0.14 computes each line by geometry or spacing under, by the line's
    lower-case name, in a fresh engine (its active earth model starts as Deri; ``Set EarthModel``
    sets the default new lines take, not the active one). The lines' Yprims are computed in the
    circuit's order. A line by geometry makes its own model active, then asks the geometry's
    constants: the geometry computes them once, under the model of the first line that asks
    (DataChanged and the frequency unchanged, it does not recompute them for the others). A
    line by spacing builds a geometry that computes its constants as it loads them, under the
    model then active (the one of the line computed before it), and makes its own active after."""
    active = EarthModel.DERI
    first: dict[str, EarthModel] = {}
    out: dict[str, EarthModel] = {}
    for obj in circuit.of_class("Line"):
        mode = _line_mode(obj) if obj.enabled else None
        if mode not in ("Geometry", "Spacing", "Wires"):
            continue
        own = _earth_model(obj, circuit)
        if mode == "Geometry":
            out[obj.name.lower()] = first.setdefault(text(obj, "Geometry").lower(), own)
        else:
            out[obj.name.lower()] = active
        active = own
    return out


# The models above, by circuit (an immutable DssCircuit is not hashable: by id, its identity checked)
_COMPUTED: dict[int, tuple[DssCircuit, dict[str, EarthModel]]] = {}


def earth_model_computed(line: DssObject, circuit: DssCircuit) -> EarthModel:
    """The earth model OpenDSS computes the line by geometry or spacing under
    (``_earth_models_computed``); the last circuit's are kept."""
    held = _COMPUTED.get(id(circuit))
    if held is None or held[0] is not circuit:
        _COMPUTED.clear()
        held = _COMPUTED[id(circuit)] = (circuit, _earth_models_computed(circuit))
    return held[1][line.name.lower()]


def line_model(line: DssObject, circuit: DssCircuit, codes: LineCodes | None = None) -> LineMatrices | LineGeometry:
    """The line's model, its data at the base frequency, in OpenDSS's conductor order
    (``codes``: the linecodes' matrices met so far, filled as they are met)."""
    f_hz = real(line, "BaseFreq", circuit.base_frequency_hz)
    mode = _line_mode(line)
    if mode == "Geometry":
        return _geometry(line, circuit)
    if mode in ("Spacing", "Wires"):
        return _spacing(line, circuit)
    if mode == "LineCode":
        code = circuit.get("LineCode", text(line, "LineCode"))
        return _linecode_matrices(line, code, f_hz, {} if codes is None else codes)
    return _own_matrices(line, f_hz)


def line_length_km(line: DssObject) -> float:
    """The line's length in km where its units are known, else as written; a switch's zero (it
    joins its buses at one place along the feeder)."""
    if line.props.get("Switch") is True:
        return 0.0
    return real(line, "Length") * METRES_PER_UNIT.get(text(line, "Units", "none"), 1000.0) / 1000.0
