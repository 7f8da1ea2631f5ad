"""OpenDSS's Vsource, Line, Transformer, Capacitor and Reactor as the circuit's branches, and
RegControl as its regulators.

Each maps the object's properties (set or OpenDSS's default) onto ``mgflow.phase``'s models,
with the node each of its terminals' conductors lands on (``dss_values.terminal``). The Vsource
is a Thevenin source: its impedance between its two terminals and its EMFs on terminal 1's
conductors (its second terminal, the earth by default, at zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from mgflow.dss import DssCircuit, DssObject
from mgflow.phase import (
    Capacitor,
    LineGeometry,
    Reactor,
    ReactorMatrix,
    ShuntConnection,
    Transformer,
    Vsource,
    Winding,
    WindingConnection,
)
from mgflow.phase.shunts import CapacitorBank, CapacitorMatrix
from mgflow.unbalanced.circuit import Branch, Regulator, Terminal, XfmrCode
from mgflow.unbalanced.dss_lines import LineCodes, line_length_km, line_model
from mgflow.unbalanced.dss_values import (
    bus_of,
    integer,
    last_set,
    positive,
    real,
    reals,
    terminal,
    text,
    unmapped,
    value_of,
)


def _f_base(obj: DssObject, circuit: DssCircuit) -> float:
    return real(obj, "BaseFreq", circuit.base_frequency_hz)


def _pair(obj: DssObject, prop: str) -> complex | None:
    if prop not in obj.props:
        return None
    r, x = (*reals(obj, prop), 0.0, 0.0)[:2]
    return complex(r, x)


def _vsource(obj: DssObject, circuit: DssCircuit) -> Vsource:
    f_hz = _f_base(obj, circuit)
    z_form = last_set(obj, ("MVASC3", "MVASC1", "Isc3", "Isc1", "R1", "X1", "R0", "X0", "Z1", "puZ1"))
    z1 = z0 = None
    if z_form in ("R1", "X1", "R0", "X0"):
        z1 = complex(real(obj, "R1", 1.65), real(obj, "X1", 6.6))
        z0 = complex(real(obj, "R0", 1.9), real(obj, "X0", 5.7))
    isc = z_form in ("Isc3", "Isc1")
    return Vsource(
        basekv=positive(obj, "BasekV"), pu=real(obj, "pu"), angle_deg=real(obj, "Angle"),
        n_phases=integer(obj, "Phases"),
        mvasc3=real(obj, "MVASC3"), mvasc1=real(obj, "MVASC1"), x1r1=real(obj, "X1R1", 4.0),
        x0r0=real(obj, "X0R0", 3.0),
        isc3_a=real(obj, "Isc3", 10000.0) if isc else None, isc1_a=real(obj, "Isc1", 10540.0) if isc else None,
        z1_ohm=z1 if z_form != "Z1" else _pair(obj, "Z1"), z0_ohm=z0 if z_form != "Z1" else _pair(obj, "Z0"),
        z2_ohm=_pair(obj, "Z2") if z_form == "Z1" else None,
        puz1=_pair(obj, "puZ1") if z_form == "puZ1" else None, puz0=_pair(obj, "puZ0") if z_form == "puZ1" else None,
        puz2=_pair(obj, "puZ2") if z_form == "puZ1" else None, base_mva=real(obj, "BaseMVA", 100.0),
        base_frequency_hz=f_hz,
    )  # fmt: skip


def _two_ends(obj: DssObject, n_conductors: int, n_phases: int) -> tuple[Terminal, Terminal]:
    return (
        terminal(bus_of(obj, "Bus1"), n_conductors, n_phases),
        terminal(bus_of(obj, "Bus2"), n_conductors, n_phases),
    )


def vsource_branch(obj: DssObject, circuit: DssCircuit) -> Branch:
    v = _vsource(obj, circuit)
    return Branch(obj.full_name, v, _two_ends(obj, v.n_phases, v.n_phases), defined=str(obj.defined))


def _winding(obj: DssObject, k: int, tap: float | None) -> Winding:
    def per(prop: str) -> object:
        value = value_of(obj, prop)
        return value[k] if isinstance(value, tuple) else value

    rneut = float(per("RNeut"))  # type: ignore[arg-type]
    pct_r = float(per("%R"))  # type: ignore[arg-type]
    if k < 2 and last_set(obj, ("%R", "%Rs", "%LoadLoss")) == "%LoadLoss":
        pct_r = real(obj, "%LoadLoss") / 2.0  # Transformer.pas: %loadloss splits over windings 1 and 2
    kv = positive(obj, "kV", float(per("kV")), f"winding {k + 1}'s kV")  # type: ignore[arg-type]
    kva = positive(obj, "kVA", float(per("kVA")), f"winding {k + 1}'s kVA")  # type: ignore[arg-type]
    return Winding(
        WindingConnection(str(per("Conn"))), kv, kva, pct_r,
        float(per("Tap")) if tap is None else tap, None if rneut < 0.0 else rneut, float(per("XNeut")),  # type: ignore[arg-type]
    )  # fmt: skip


def transformer_model(obj: DssObject, circuit: DssCircuit, taps: tuple[float, ...] | None = None) -> Transformer:
    n_w = integer(obj, "Windings")
    if n_w not in (2, 3):
        raise unmapped(obj, f"{n_w} windings (2 or 3 are modelled)", "Windings")
    lead = text(obj, "LeadLag", "lag").lower().startswith(("lead", "euro"))  # else lag, ANSI
    return Transformer(
        tuple(_winding(obj, k, None if taps is None else taps[k]) for k in range(n_w)),
        integer(obj, "Phases"), real(obj, "XHL"), real(obj, "XHT"), real(obj, "XLT"),
        real(obj, "%NoLoadLoss"), real(obj, "%IMag"), real(obj, "ppm_Antifloat"), lead,
        bool(obj.props.get("XRConst", False)), _f_base(obj, circuit),
    )  # fmt: skip


XfmrCodes = dict[str, XfmrCode]  # each XfmrCode used, by its lower-case name, modelled once per circuit


def transformer_branch(obj: DssObject, circuit: DssCircuit, codes: XfmrCodes | None = None) -> Branch:
    t = transformer_model(obj, circuit)
    ends = tuple(terminal(bus, t.n_conductors, t.n_phases) for bus in obj.terminals)
    code = _xfmrcode(obj, circuit, {} if codes is None else codes)
    return Branch(obj.full_name, t, ends, defined=str(obj.defined), xfmrcode=code)


def _xfmrcode(obj: DssObject, circuit: DssCircuit, codes: XfmrCodes) -> XfmrCode | None:
    """The XfmrCode the transformer named, as the transformer its data alone make (the reader
    copied them in where it was named; what the transformer set after overrides them)."""
    if "XfmrCode" not in obj.props:
        return None
    name = text(obj, "XfmrCode").lower()
    if name not in codes:
        code = circuit.get("XfmrCode", name)
        codes[name] = XfmrCode(code.name, transformer_model(code, circuit))
    return codes[name]


def _shunt_conn(obj: DssObject) -> ShuntConnection:
    return ShuntConnection(text(obj, "Conn", "wye"))


def _shunt_terminals(obj: DssObject, n: int, conn: ShuntConnection) -> tuple[Terminal, ...]:
    """A wye bank's two terminals of n conductors; a delta bank's one (n + 1 for 1 or 2 phases)."""
    if conn is ShuntConnection.DELTA:
        return (terminal(bus_of(obj, "Bus1"), n if n > 2 else n + 1, n),)
    return _two_ends(obj, n, n)


_CAPACITOR_STEP_PROPS = frozenset(("NumSteps", "kvar", "Cuf", "CMatrix", "R", "XL", "Harm", "States"))


@dataclass
class _CapacitorSteps:
    """A capacitor's per-step data as Capacitor.pas holds it while its properties are set: spec
    1 kvar, 2 Cuf, 3 CMatrix; R, XL, harmonic and state per step."""

    spec: int = 1
    kvar: list[float] = field(default_factory=lambda: [1200.0])
    cuf: list[float] = field(default_factory=lambda: [0.0])
    r: list[float] = field(default_factory=lambda: [0.0])
    xl: list[float] = field(default_factory=lambda: [0.0])
    harm: list[float] = field(default_factory=lambda: [0.0])
    states: list[float] = field(default_factory=lambda: [1.0])
    harm_sets_xl: bool = False

    def sized(self, obj: DssObject, prop: str) -> list[float]:
        """The array as OpenDSS stores it: the step count's first values, zeros after the given."""
        n = len(self.states)
        return (list(reals(obj, prop)) + [0.0] * n)[:n]

    def set(self, obj: DssObject, prop: str) -> None:
        if prop == "NumSteps":
            self.set_num_steps(integer(obj, prop))
        elif prop in ("kvar", "Cuf", "CMatrix"):
            self.spec = {"kvar": 1, "Cuf": 2, "CMatrix": 3}[prop]
            if prop != "CMatrix":
                setattr(self, prop.lower(), self.sized(obj, prop))
        elif prop == "R":
            self.r = self.sized(obj, prop)
        elif prop == "XL":
            self.xl = self.sized(obj, prop)
            # Capacitor.pas: "put in something so it doesn't fail"
            self.r = [abs(x) / 1000.0 if x != 0.0 and r == 0.0 else r for r, x in zip(self.r, self.xl, strict=True)]
            self.harm_sets_xl = False
        elif prop == "Harm":
            self.harm = self.sized(obj, prop)
            self.harm_sets_xl = True
        else:
            self.states = self.sized(obj, prop)

    def set_num_steps(self, n: int) -> None:
        """Capacitor.pas going from one step to n: a kvar bank keeps its size (kvar / n, R and XL
        times n per step), a Cuf or CMatrix bank repeats its step; every step on."""
        if n == len(self.states):
            return
        split = n if self.spec == 1 else 1
        self.kvar = [self.kvar[0] / split] * n
        self.cuf = [self.cuf[0]] * n
        self.r, self.xl = [self.r[0] * split] * n, [self.xl[0] * split] * n
        self.harm, self.states = [self.harm[0]] * n, [1.0] * n


def _capacitor_steps(obj: DssObject, circuit: DssCircuit) -> list[Capacitor | CapacitorMatrix]:
    """The bank's steps that are on, as Capacitor.pas computes them: a kvar bank's steps all
    take the capacitance of the first step's kvar (RecalcElementData), a Cuf bank's each its own;
    a harmonic sets the step's XL to tune it, with R = XL / 1000 where R is zero."""
    n, conn, f_hz = integer(obj, "Phases"), _shunt_conn(obj), _f_base(obj, circuit)
    data = _CapacitorSteps()
    for prop in obj.props:
        if prop in _CAPACITOR_STEP_PROPS:
            data.set(obj, prop)
    if data.spec == 3:
        key = next((p for p in ("R", "XL", "Harm") if p in obj.props), None)
        if key is not None or conn is ShuntConnection.DELTA:
            # OpenDSS 0.14 inverts a singular matrix there (R, XL) or overruns it (delta)
            raise unmapped(obj, "a capacitor by CMatrix with R, XL, Harm or conn=delta", key or "Conn")
        c_matrix = np.array(value_of(obj, "CMatrix"), dtype=float)
        return [CapacitorMatrix(c_matrix, f_hz) for state in data.states if state == 1.0]
    kv = positive(obj, "kV")
    steps = [
        Capacitor(data.kvar[0], kv, n, conn, c_uf=data.cuf[k] if data.spec == 2 else None, base_frequency_hz=f_hz)
        for k in range(len(data.states))
    ]
    for k, step in enumerate(steps):
        xl = data.xl[k]
        filtered = data.r[k] + abs(xl) > 0.0 or (data.harm_sets_xl and data.harm[k] != 0.0)
        if filtered and step.capacitance_f() == 0.0 and data.states[k] == 1.0:
            # a missing Cuf is zero: OpenDSS's Yprim is then NaN
            raise unmapped(obj, f"step {k + 1} has no capacitance and a series reactor", "Cuf")
        if data.harm_sets_xl:
            h = data.harm[k]
            xl = 1.0 / (2.0 * math.pi * f_hz * step.capacitance_f()) / h**2 if h != 0.0 else 0.0
        r = data.r[k] if not data.harm_sets_xl or data.r[k] != 0.0 else xl / 1000.0
        steps[k] = replace(step, r_ohm=r, xl_ohm=xl)
    return [s for s, state in zip(steps, data.states, strict=True) if state == 1.0]


def capacitor_branch(obj: DssObject, circuit: DssCircuit) -> Branch | None:
    """The bank's steps that are on (OpenDSS's ``states``, all on by default): one step as its
    model, several as a CapacitorBank; none, no branch."""
    n, conn = integer(obj, "Phases"), _shunt_conn(obj)
    on = _capacitor_steps(obj, circuit)
    if not on:
        return None
    model = on[0] if len(on) == 1 else CapacitorBank(tuple(on))
    return Branch(obj.full_name, model, _shunt_terminals(obj, n, conn), defined=str(obj.defined))


# Reactor.pas's SpecType: which property, set last, gives the reactor's impedance
_REACTOR_SPEC = {"kvar": 1, "X": 2, "Z": 2, "LmH": 2, "RMatrix": 3, "XMatrix": 3, "Z1": 4}


def _reactor_z_ohm(obj: DssObject, f_hz: float) -> complex:
    """Reactor.pas's Z = R + jX as the script leaves it: R and Z write its real part, X, Z and LmH
    its imaginary part (LmH as 2 pi f_base L), the last written wins."""
    r = x = 0.0
    for prop in obj.props:
        if prop in ("R", "Z"):
            r = real(obj, "R") if prop == "R" else (_pair(obj, "Z") or 0j).real
        if prop in ("X", "Z", "LmH"):
            if prop == "LmH":
                x = real(obj, "LmH") * 1e-3 * 2.0 * math.pi * f_hz
            else:
                x = real(obj, "X") if prop == "X" else (_pair(obj, "Z") or 0j).imag
    return complex(r, x)


def reactor_model(obj: DssObject, circuit: DssCircuit) -> Reactor | ReactorMatrix:
    """A reactor by rating (kvar, kV: X from them, R as written), by R + jX (``x``, ``z``, ``lmh``),
    by matrices or by sequence impedances, whichever was set last (Reactor.pas's SpecType)."""
    n, conn, f_hz = integer(obj, "Phases"), _shunt_conn(obj), _f_base(obj, circuit)
    key = next((p for p in ("RCurve", "LCurve") if p in obj.props), None)
    if key is not None:
        raise unmapped(obj, "reactors with an R or L curve (XYCurve) are not modelled", key)
    spec = _REACTOR_SPEC[last_set(obj, tuple(_REACTOR_SPEC)) or "kvar"]
    if spec in (3, 4) and conn is ShuntConnection.DELTA:
        raise unmapped(obj, "a delta reactor by matrices or sequence impedances", "Conn")
    if spec == 3:
        missing = next((p for p in ("RMatrix", "XMatrix") if p not in obj.props), None)
        if missing is not None:  # OpenDSS 0.14 reads an unallocated matrix there
            raise unmapped(obj, "a reactor by matrices needs both RMatrix and XMatrix", missing)
        r_m, x_m = (np.array(value_of(obj, p), dtype=float) for p in ("RMatrix", "XMatrix"))
        return ReactorMatrix(r_m, x_m, bool(obj.props.get("Parallel", False)), f_hz)
    if spec == 4:
        z1 = _pair(obj, "Z1") or 0j
        return ReactorMatrix.from_sequence(z1, _pair(obj, "Z0") or z1, _pair(obj, "Z2"), n, f_hz)
    z = _reactor_z_ohm(obj, f_hz)
    return Reactor(
        real(obj, "kvar"), positive(obj, "kV"), n, conn, z.real, z.imag if spec == 2 else None,
        real(obj, "Rp") if "Rp" in obj.props else None, f_hz,
    )  # fmt: skip


def reactor_branch(obj: DssObject, circuit: DssCircuit) -> Branch:
    model = reactor_model(obj, circuit)
    n, conn = integer(obj, "Phases"), _shunt_conn(obj)
    return Branch(obj.full_name, model, _shunt_terminals(obj, n, conn), defined=str(obj.defined))


def line_branch(obj: DssObject, circuit: DssCircuit, codes: LineCodes | None = None) -> Branch:
    positive(obj, "Length")  # its impedance scales with it: zero is a short, negative no line
    model = line_model(obj, circuit, codes)
    n = model.n_conductors
    # a line by geometry or spacing has as many phases as its terminals have conductors
    # (Line.pas's FetchGeometryCode, FetchLineSpacing): a kept neutral defaults to node 4
    ends = _two_ends(obj, n, n if isinstance(model, LineGeometry) else integer(obj, "Phases"))
    return Branch(obj.full_name, model, ends, line_length_km(obj), str(obj.defined))


def _per_winding(obj: DssObject, prop: str, k: int) -> float:
    value = value_of(obj, prop)
    picked = value[k] if isinstance(value, tuple) else value
    assert isinstance(picked, (int, float)), (obj.full_name, prop, picked)
    return float(picked)


def _pt_phase(obj: DssObject) -> int | str:
    raw = text(obj, "PTPhase", "1").lower()
    return raw if raw in ("max", "min") else int(raw) - 1


def regulator(obj: DssObject, circuit: DssCircuit) -> Regulator:
    key = next((k for k in ("Reversible", "Bus", "VLimit") if obj.props.get(k) not in (None, False)), None)
    if key is not None:
        raise unmapped(obj, "reversible, remote-bus and vlimit regulators are not modelled", key)
    xf = circuit.get("Transformer", text(obj, "Transformer"))
    winding = integer(obj, "Winding") - 1
    tap_winding = int(real(obj, "TapWinding", float(winding + 1))) - 1
    lo, hi = _per_winding(xf, "MinTap", tap_winding), _per_winding(xf, "MaxTap", tap_winding)
    return Regulator(
        obj.name, xf.name.lower(), winding, tap_winding, real(obj, "VReg"), real(obj, "Band"), real(obj, "PTRatio"),
        real(obj, "CTPrim"), complex(real(obj, "R"), real(obj, "X")), real(obj, "Delay"),
        integer(obj, "MaxTapChange"), _pt_phase(obj), (hi - lo) / _per_winding(xf, "NumTaps", tap_winding), lo, hi,
    )  # fmt: skip
