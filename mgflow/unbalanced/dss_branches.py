"""OpenDSS's Vsource, Line, Transformer, Capacitor and Reactor as the circuit's branches, and
RegControl as its regulators.

Each maps the object's properties (set or OpenDSS's default) onto ``mgflow.phase``'s models,
with the node each of its terminals' conductors lands on (``dss_values.terminal``). The Vsource
is a Thevenin source: its impedance between its two terminals and its EMFs on terminal 1's
conductors (its second terminal, the earth by default, at zero).
"""

from __future__ import annotations

from mgflow.dss import DssCircuit, DssObject
from mgflow.phase import (
    Capacitor,
    Reactor,
    ReactorMatrix,
    ShuntConnection,
    Transformer,
    Vsource,
    Winding,
    WindingConnection,
)
from mgflow.unbalanced.circuit import Branch, Regulator, Terminal
from mgflow.unbalanced.dss_lines import LineCodes, line_length_km, line_model
from mgflow.unbalanced.dss_values import (
    bus_of,
    integer,
    last_set,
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
        basekv=real(obj, "BasekV"), pu=real(obj, "pu"), angle_deg=real(obj, "Angle"), n_phases=integer(obj, "Phases"),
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
    return Winding(
        WindingConnection(str(per("Conn"))), float(per("kV")), float(per("kVA")), pct_r,  # type: ignore[arg-type]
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


def transformer_branch(obj: DssObject, circuit: DssCircuit) -> Branch:
    t = transformer_model(obj, circuit)
    ends = tuple(terminal(bus, t.n_conductors, t.n_phases) for bus in obj.terminals)
    return Branch(obj.full_name, t, ends, defined=str(obj.defined))


def _shunt_conn(obj: DssObject) -> ShuntConnection:
    return ShuntConnection(text(obj, "Conn", "wye"))


def _shunt_terminals(obj: DssObject, n: int, conn: ShuntConnection) -> tuple[Terminal, ...]:
    """A wye bank's two terminals of n conductors; a delta bank's one (n + 1 for 1 or 2 phases)."""
    if conn is ShuntConnection.DELTA:
        return (terminal(bus_of(obj, "Bus1"), n if n > 2 else n + 1, n),)
    return _two_ends(obj, n, n)


def capacitor_branch(obj: DssObject, circuit: DssCircuit) -> Branch | None:
    """The bank's steps that are on (OpenDSS's ``states``, all on by default) as one bank."""
    n, conn, f_hz = integer(obj, "Phases"), _shunt_conn(obj), _f_base(obj, circuit)
    kvar = reals(obj, "kvar")
    states = reals(obj, "States") if "States" in obj.props else (1.0,) * len(kvar)
    on_kvar = sum(k for k, s in zip(kvar, states, strict=False) if s > 0)
    if any(p in obj.props for p in ("CMatrix", "Cuf", "R", "XL")):
        raise unmapped(
            obj,
            "capacitors by Cuf, CMatrix, R or XL are not mapped yet",
            next(p for p in ("CMatrix", "Cuf", "R", "XL") if p in obj.props),
        )
    if on_kvar == 0.0:
        return None
    c = Capacitor(on_kvar, real(obj, "kV"), n, conn, base_frequency_hz=f_hz)
    return Branch(obj.full_name, c, _shunt_terminals(obj, n, conn), defined=str(obj.defined))


def reactor_branch(obj: DssObject, circuit: DssCircuit) -> Branch:
    n, conn, f_hz = integer(obj, "Phases"), _shunt_conn(obj), _f_base(obj, circuit)
    form = last_set(obj, ("kvar", "X", "R", "RMatrix", "XMatrix", "Z1", "Z0", "Z2", "Z", "LmH"))
    if form in ("RMatrix", "XMatrix", "Z", "LmH"):
        raise unmapped(obj, f"reactors by {form} are not mapped yet", form)
    if form in ("Z1", "Z0", "Z2"):
        z1 = _pair(obj, "Z1") or 0j
        model: Reactor | ReactorMatrix = ReactorMatrix.from_sequence(
            z1, _pair(obj, "Z0") or z1, _pair(obj, "Z2"), n, f_hz
        )
    else:
        model = Reactor(
            real(obj, "kvar"), real(obj, "kV"), n, conn, real(obj, "R", 0.0),
            real(obj, "X") if form in ("X", "R") and "X" in obj.props else None,
            real(obj, "Rp") if "Rp" in obj.props else None, f_hz,
        )  # fmt: skip
    return Branch(obj.full_name, model, _shunt_terminals(obj, n, conn), defined=str(obj.defined))


def line_branch(obj: DssObject, circuit: DssCircuit, codes: LineCodes | None = None) -> Branch:
    model = line_model(obj, circuit, codes)
    n = model.n_conductors
    ends = _two_ends(obj, n, integer(obj, "Phases"))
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
