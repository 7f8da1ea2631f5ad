"""OpenDSS's Vsource, Transformer, Capacitor and Reactor as stamps on the phase network.

Each maps the object's properties (set or OpenDSS's default) onto ``mgflow.phase``'s models and
lands its terminals' conductors on the named nodes (``dss_values.terminal_nodes``). The Vsource
is a Thevenin source: its impedance between its two terminals and its EMFs on terminal 1's
conductors (its second terminal, the earth by default, at zero), a Norton current Yprim e.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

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
    capacitor_yprim,
    reactor_matrix_yprim,
    reactor_yprim,
    transformer_yprim,
    vsource_emf,
    vsource_yprim,
)
from mgflow.unbalanced.dss_lines import LineCodes, line_yprim_at_base
from mgflow.unbalanced.dss_values import (
    bus_of,
    integer,
    last_set,
    real,
    reals,
    terminal_nodes,
    text,
    unmapped,
    value_of,
)
from mgflow.unbalanced.network import Nodes, Stamp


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


def vsource_stamp(obj: DssObject, circuit: DssCircuit, nodes: Nodes) -> Stamp:
    v = _vsource(obj, circuit)
    n = v.n_phases
    on = terminal_nodes(nodes, bus_of(obj, "Bus1"), n, n) + terminal_nodes(nodes, bus_of(obj, "Bus2"), n, n)
    emf = np.concatenate([vsource_emf(v), np.zeros(n, dtype=complex)])
    return Stamp(vsource_yprim(v, v.base_frequency_hz), tuple(on), emf)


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


def transformer_stamp(
    obj: DssObject, circuit: DssCircuit, nodes: Nodes, taps: Mapping[str, tuple[float, ...]]
) -> Stamp:
    t = transformer_model(obj, circuit, taps.get(obj.name.lower()))
    on: list[int] = []
    for bus in obj.terminals:
        on += terminal_nodes(nodes, bus, t.n_conductors, t.n_phases)
    return Stamp(transformer_yprim(t, t.base_frequency_hz), tuple(on))


def _shunt_conn(obj: DssObject) -> ShuntConnection:
    return ShuntConnection(text(obj, "Conn", "wye"))


def _shunt_nodes(obj: DssObject, nodes: Nodes, n: int, conn: ShuntConnection) -> list[int]:
    """A wye bank's two terminals of n conductors; a delta bank's one (n + 1 for 1 or 2 phases)."""
    if conn is ShuntConnection.DELTA:
        return terminal_nodes(nodes, bus_of(obj, "Bus1"), n if n > 2 else n + 1, n)
    return terminal_nodes(nodes, bus_of(obj, "Bus1"), n, n) + terminal_nodes(nodes, bus_of(obj, "Bus2"), n, n)


def capacitor_stamp(obj: DssObject, circuit: DssCircuit, nodes: Nodes) -> Stamp | None:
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
    return Stamp(capacitor_yprim(c, f_hz), tuple(_shunt_nodes(obj, nodes, n, conn)))


def reactor_stamp(obj: DssObject, circuit: DssCircuit, nodes: Nodes) -> Stamp:
    n, conn, f_hz = integer(obj, "Phases"), _shunt_conn(obj), _f_base(obj, circuit)
    form = last_set(obj, ("kvar", "X", "R", "RMatrix", "XMatrix", "Z1", "Z0", "Z2", "Z", "LmH"))
    if form in ("RMatrix", "XMatrix", "Z", "LmH"):
        raise unmapped(obj, f"reactors by {form} are not mapped yet", form)
    if form in ("Z1", "Z0", "Z2"):
        z1 = _pair(obj, "Z1") or 0j
        m = ReactorMatrix.from_sequence(z1, _pair(obj, "Z0") or z1, _pair(obj, "Z2"), n, f_hz)
        y = reactor_matrix_yprim(m, f_hz)
    else:
        r = Reactor(
            real(obj, "kvar"), real(obj, "kV"), n, conn, real(obj, "R", 0.0),
            real(obj, "X") if form in ("X", "R") and "X" in obj.props else None,
            real(obj, "Rp") if "Rp" in obj.props else None, f_hz,
        )  # fmt: skip
        y = reactor_yprim(r, f_hz)
    return Stamp(y, tuple(_shunt_nodes(obj, nodes, n, conn)))


def line_stamp(obj: DssObject, circuit: DssCircuit, nodes: Nodes, codes: LineCodes | None = None) -> Stamp:
    y = line_yprim_at_base(obj, circuit, codes)
    n = y.shape[0] // 2
    n_phases = integer(obj, "Phases")
    ends = (terminal_nodes(nodes, bus_of(obj, b), n, n_phases) for b in ("Bus1", "Bus2"))
    return Stamp(y, tuple(node for end in ends for node in end))
