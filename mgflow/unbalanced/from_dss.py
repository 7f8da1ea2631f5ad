"""An OpenDSS circuit (``mgflow.dss.read_dss``) as a ``PhaseCircuit``, and its power flow.

Every enabled element becomes a branch or an injection on nodes named ``<bus>.<k>`` as OpenDSS
names them (bus lower-case, k its conductor's node number; 0, the earth, is no node): Vsource
(Thevenin: its impedance and its EMFs), Line, Transformer, Capacitor, Reactor as branches; Load,
Generator and PVSystem as injections by their laws of |V|; each enabled RegControl with a tap
change allowed as a regulator (``regcontrol`` runs its loop). CapControl is not modelled: the
capacitors stay as the script leaves them, with a note.
"""

from __future__ import annotations

from collections.abc import Mapping

from mgflow.dss import DssCircuit, DssObject
from mgflow.unbalanced import dss_branches as br
from mgflow.unbalanced.allocation import collector_paused
from mgflow.unbalanced.build import NetworkSolution, build_network, solve_network
from mgflow.unbalanced.circuit import Branch, Injection, PhaseCircuit
from mgflow.unbalanced.dss_lines import LineCodes
from mgflow.unbalanced.dss_loads import generator_injection, load_injection, pv_injection
from mgflow.unbalanced.dss_values import integer, text, unmapped

# Classes that hold data, measure, or control (controls act through the regulators), not elements.
_LIBRARY = ("linecode", "linegeometry", "linespacing", "wiredata", "cndata", "tsdata", "xfmrcode", "loadshape")
_PASSIVE = frozenset((*_LIBRARY, "energymeter", "monitor", "regcontrol", "capcontrol"))
_INJECTIONS = {"load": load_injection, "generator": generator_injection, "pvsystem": pv_injection}


def _branch(obj: DssObject, circuit: DssCircuit, codes: LineCodes, xfmrcodes: br.XfmrCodes) -> Branch | None:
    cls = obj.cls.lower()
    if cls == "vsource":
        return br.vsource_branch(obj, circuit)
    if cls == "line":
        return br.line_branch(obj, circuit, codes)
    if cls == "transformer":
        return br.transformer_branch(obj, circuit, xfmrcodes)
    if cls == "capacitor":
        return br.capacitor_branch(obj, circuit)
    if cls == "reactor":
        return br.reactor_branch(obj, circuit)
    raise unmapped(obj, f"OpenDSS class {obj.cls} is not mapped to the phase network")


def _capcontrol_notes(capcontrols: list[DssObject]) -> tuple[str, ...]:
    return tuple(
        f"{o.full_name} ({o.defined}): capacitor controls are not modelled; "
        f"Capacitor.{o.value('Capacitor')} stays as the script leaves it"
        for o in capcontrols
        if o.enabled
    )


def _unitless_lines_note(lines: list[DssObject], circuit: DssCircuit) -> tuple[str, ...]:
    """Lines whose length and data carry no units (neither the line's nor its linecode's): their
    impedances are right (data per unit of the length as written), but no km is known; the
    profile's distances and a converted case's length_km hold that unit (IEEE 123's kft)."""
    unitless = [
        o
        for o in lines
        if o.enabled
        and o.props.get("Switch") is not True  # a switch has no length along the feeder
        and "Geometry" not in o.props
        and "Spacing" not in o.props
        and text(o, "Units", "none") == "none"
        and ("LineCode" not in o.props or text(circuit.get("LineCode", text(o, "LineCode")), "Units", "none") == "none")
    ]
    if not unitless:
        return ()
    first = unitless[0]
    return (
        f"{len(unitless)} line(s), {first.full_name} ({first.defined}) the first, give no length units: "
        "their lengths are as written, and the profile's km and a converted case's length_km are that unit",
    )


def phase_circuit(circuit: DssCircuit) -> PhaseCircuit:
    """The circuit's enabled elements and regulators as typed models."""
    with collector_paused():
        return _phase_circuit(circuit)


def _phase_circuit(circuit: DssCircuit) -> PhaseCircuit:
    branches: list[Branch] = []
    injections: list[Injection] = []
    codes: LineCodes = {}
    xfmrcodes: br.XfmrCodes = {}
    of_class: dict[str, list[DssObject]] = {"line": [], "regcontrol": [], "capcontrol": []}  # one pass, not three
    for obj in circuit.objects:
        cls = obj.cls.lower()
        if cls in of_class:
            of_class[cls].append(obj)
        if not obj.enabled or cls in _PASSIVE:
            continue
        if cls in _INJECTIONS:
            injections.append(_INJECTIONS[cls](obj, circuit))
            continue
        branch = _branch(obj, circuit, codes, xfmrcodes)
        if branch is not None:
            branches.append(branch)
    enabled = (o for o in of_class["regcontrol"] if o.enabled and integer(o, "MaxTapChange") > 0)
    return PhaseCircuit(
        circuit.name,
        str(circuit.source),
        circuit.base_frequency_hz,
        tuple(circuit.voltage_bases_kv),
        tuple(branches),
        tuple(injections),
        tuple(br.regulator(o, circuit) for o in enabled),
        _capcontrol_notes(of_class["capcontrol"]) + _unitless_lines_note(of_class["line"], circuit),
    )


def solve_dss(
    circuit: DssCircuit,
    taps: Mapping[str, tuple[float, ...]] | None = None,
    tol_pu: float = 1e-10,
    max_iter: int = 30,
) -> NetworkSolution:
    """The circuit's power flow at the script's taps (or ``taps``, by transformer name, one per
    winding, e.g. those a control loop settled on), no control acting."""
    phase = phase_circuit(circuit)
    return solve_network(build_network(phase.with_taps(taps or {})), tol_pu, max_iter)


__all__ = ["phase_circuit", "solve_dss"]
