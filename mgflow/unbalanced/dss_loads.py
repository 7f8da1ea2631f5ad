"""OpenDSS loads, generators and PV systems as the circuit's injections.

A load of n phases is n units, each drawing its model's law (``OPENDSS_LOAD_KINDS[model]``) of
|V| across it on the load's own base (Load.pas's VBase): wye, phase i to the load's neutral
conductor (the earth unless its bus names one), kV / sqrt 3 for 2 or 3 phases and kV for one;
delta, conductor i to i + 1 (the ring closed for 3 phases), kV line to line. Its rated powers
(kW with PF, kW with kvar or kVA with PF: the last of kW, kvar, kVA set decides) are split evenly, scaled by the
circuit's ``loadmult`` unless its status is fixed (models 6 and 7: their P only).

A Generator of model 1 feeds constant P and Q inside vminpu < v <= vmaxpu and is the admittance
of that power at vminpu (below) or vmaxpu (above), with no vlowpu ramp (Generator.pas,
DoConstantPQGen): a load of minus its power under that law.
"""

from __future__ import annotations

import math
from typing import Any

from mgflow.dss import DssCircuit, DssObject
from mgflow.kinds.base import LoadKind, apart
from mgflow.kinds.opendss_loads import OPENDSS_LOAD_KINDS, Regions, banded
from mgflow.unbalanced.circuit import Injection, Node, Piece
from mgflow.unbalanced.dss_values import (
    bus_of,
    conductors,
    integer,
    last_set,
    positive,
    real,
    reals,
    text,
    unit_voltage_v,
    unmapped,
)

# a kind's parameter -> the Load property holding it (ZIPV's seven values by index)
_PARAMETER_PROPS = {"vminpu": "VMinpu", "vmaxpu": "VMaxpu", "vlowpu": "VLowpu", "cvrwatts": "CVRWatts"}
_PARAMETER_PROPS["cvrvars"] = "CVRVars"
_ZIPV = ("zipv_z_p", "zipv_i_p", "zipv_p_p", "zipv_z_q", "zipv_i_q", "zipv_p_q", "zipv_vcutoff_pu")
# Models whose Q is the rated kvar's whatever the load multiplier (Load.pas: DoFixedQ, DoFixedQZ
# take varBase, unscaled; their P scales).
_FIXED_Q_MODELS = (6, 7)
_PARAMETER_DEFAULTS = {"vminpu": 0.95, "vmaxpu": 1.05, "vlowpu": 0.5, "cvrwatts": 1.0, "cvrvars": 2.0}


def _admittance_piece(v: Any, scale: Any) -> tuple[Any, Any]:
    return scale * v * v, 2.0 * scale * v


def _generator_factors(v: Any, vmin: Any, vmax: Any) -> tuple[tuple[Any, Any], tuple[Any, Any]]:
    low, high = _admittance_piece(v, 1.0 / (vmin * vmin)), _admittance_piece(v, 1.0 / (vmax * vmax))
    # vlowpu 0: the switch's first branch (v <= 0) is never taken, the ramp region is the admittance
    axis = Regions(low, (1.0 + 0.0 * v, 0.0 * v), high)
    piece = banded(v, 0.0, vmin, vmax, axis)
    return piece, piece


def _generator_law(v_pu: Any, nu: Any, p_pu: Any, q_pu: Any, vmin: Any, vmax: Any) -> tuple[Any, Any]:
    (fp, _), (fq, _) = _generator_factors(v_pu, vmin, vmax)
    return p_pu * fp, q_pu * fq


def _generator_derivative(v_pu: Any, nu: Any, p_pu: Any, q_pu: Any, vmin: Any, vmax: Any) -> tuple[Any, ...]:
    (_, dp), (_, dq) = _generator_factors(v_pu, vmin, vmax)
    return p_pu * dp, q_pu * dq, 0.0 * p_pu, 0.0 * q_pu


GENERATOR_PQ = LoadKind(
    "opendss_generator_pq",
    "OpenDSS generator model 1 as a load of minus its power: constant P, Q in the band, the admittance "
    "at vminpu below it and at vmaxpu above it",
    (),
    ("vminpu", "vmaxpu"),
    _generator_law,
    _generator_derivative,
    lambda load, source: iter(()),
    law_and_slope=apart(_generator_law, _generator_derivative),
)


def _kvar_of_pf(kw: float, pf: float) -> float:
    """kW tan(acos |PF|), negative for a negative (leading) PF."""
    return math.copysign(kw * math.sqrt(max(1.0 / (pf * pf) - 1.0, 0.0)), pf) if pf != 0.0 else 0.0


def _load_powers_kw(obj: DssObject) -> tuple[float, float]:
    """A load's (kW, kvar) as DSS C-API 0.14's Load.pas resolves them: the last of kW, kvar and
    kVA the script set decides (LoadSpecType): kW with PF, kW with kvar, or kVA with PF."""
    pf = real(obj, "PF", 0.88)
    spec = last_set(obj, ("kW", "kvar", "kVA"))
    if spec == "kVA":
        kw = real(obj, "kVA") * abs(pf)
        return kw, _kvar_of_pf(kw, pf)
    kw = real(obj, "kW")
    return (kw, real(obj, "kvar")) if spec == "kvar" else (kw, _kvar_of_pf(kw, pf))


def _generator_powers_kw(obj: DssObject) -> tuple[float, float]:
    """A generator's (kW, kvar) as Generator.pas resolves them, in the order they were set: kvar
    sets the PF of the kW at that moment, kW keeps the PF, PF sets it; kVA does not enter."""
    kw, pf = 1000.0, 0.88  # Generator.pas's defaults
    for prop in obj.props:
        if prop == "kW":
            kw = real(obj, "kW")
        elif prop == "PF":
            pf = real(obj, "PF")
        elif prop == "kvar":
            kvar = real(obj, "kvar")
            s = math.hypot(kw, kvar)
            pf = math.copysign(kw / s, kvar) if s > 0.0 else 1.0
    return kw, _kvar_of_pf(kw, pf)


def _unit_ends(obj: DssObject, n: int, conn: str) -> list[tuple[Node, Node]]:
    """Each unit's (from, to) nodes: wye, phase i to the neutral conductor; delta, i to i + 1."""
    spec = bus_of(obj, "Bus1")
    bus = spec.name.lower()
    if conn == "wye":
        on = conductors(spec, n + 1, n)
        return [((bus, on[i]), (bus, on[n])) for i in range(n)]
    n_cond = n if n > 2 else n + 1
    on = conductors(spec, n_cond, n)
    return [((bus, on[i]), (bus, on[(i + 1) % n_cond])) for i in range(n)]


def _load_parameters(obj: DssObject, kind: LoadKind) -> tuple[float, ...]:
    values = []
    for name in kind.parameters:
        if name in _ZIPV:
            values.append(reals(obj, "ZIPV")[_ZIPV.index(name)])
        else:
            values.append(real(obj, _PARAMETER_PROPS[name], _PARAMETER_DEFAULTS[name]))
    return tuple(values)


def _loadmult(circuit: DssCircuit) -> float:
    return float(circuit.options.get("Loadmult", "1").strip("[]() "))


def load_injection(obj: DssObject, circuit: DssCircuit) -> Injection:
    model = integer(obj, "Model")
    kind = OPENDSS_LOAD_KINDS.get(model)
    if kind is None:
        raise unmapped(obj, f"load model {model} is not one of OpenDSS's 1-8", "Model")
    n, conn = integer(obj, "Phases"), text(obj, "Conn", "wye")
    kw, kvar = _load_powers_kw(obj)
    mult = 1.0 if text(obj, "Status", "variable").lower().startswith("f") else _loadmult(circuit)
    q_mult = 1.0 if model in _FIXED_Q_MODELS else mult
    p_w, q_var = kw * 1000.0 * mult / n, kvar * 1000.0 * q_mult / n
    pieces = tuple(Piece(f, t, p_w, q_var) for f, t in _unit_ends(obj, n, conn))
    v_base = unit_voltage_v(positive(obj, "kV"), n, conn)
    return Injection(obj.full_name, kind, v_base, _load_parameters(obj, kind), pieces, str(obj.defined))


def generator_injection(obj: DssObject, circuit: DssCircuit) -> Injection:
    model = integer(obj, "Model")
    if model != 1:
        raise unmapped(obj, f"generator model {model} (only model 1, constant P, Q, is mapped)", "Model")
    return _grid_feeding(obj, *_generator_powers_kw(obj))


def _grid_feeding(obj: DssObject, kw: float, kvar: float) -> Injection:
    """A model-1 Generator or PVSystem injecting (kw, kvar), shared evenly by its phases, by
    the generator's band law (vminpu 0.90, vmaxpu 1.10 by default)."""
    n, conn = integer(obj, "Phases"), text(obj, "Conn", "wye")
    v_base = unit_voltage_v(positive(obj, "kV"), n, conn)
    band = (real(obj, "VMinpu", 0.90), real(obj, "VMaxpu", 1.10))
    pieces = tuple(Piece(f, t, -kw * 1000.0 / n, -kvar * 1000.0 / n) for f, t in _unit_ends(obj, n, conn))
    return Injection(obj.full_name, GENERATOR_PQ, v_base, band, pieces, str(obj.defined))


def _pv_powers_kw(obj: DssObject) -> tuple[float, float]:
    """A PVSystem's (kW, kvar) at its first solve (no shapes): the panel's Pmpp irradiance, capped
    at %Pmpp, off below %cutin of kVA; kvar or PF's (whichever was set last) within kvarMax; then
    P cut back to the kVA rating (OpenDSS's default var priority)."""
    kva = real(obj, "kVA")
    kw = min(real(obj, "Pmpp") * real(obj, "Irradiance"), real(obj, "Pmpp") * real(obj, "%Pmpp", 100.0) / 100.0)
    if kw < real(obj, "%CutIn", 20.0) / 100.0 * kva:
        return 0.0, 0.0
    by_kvar = last_set(obj, ("kvar", "PF")) == "kvar"
    kvar = real(obj, "kvar") if by_kvar else _kvar_of_pf(kw, real(obj, "PF"))
    kvar_max = real(obj, "kvarMax", kva)
    kvar = max(min(kvar, kvar_max), -kvar_max)
    if kw * kw + kvar * kvar > kva * kva:
        kw = math.sqrt(max(kva * kva - kvar * kvar, 0.0))
    return kw, kvar


def pv_injection(obj: DssObject, circuit: DssCircuit) -> Injection:
    """A PVSystem of model 1 as a generator of model 1 (PVSystem.pas: the same band law)."""
    model = integer(obj, "Model") if "Model" in obj.props else 1
    if model != 1:
        raise unmapped(obj, f"PVSystem model {model} (only model 1, constant P, Q, is mapped)", "Model")
    return _grid_feeding(obj, *_pv_powers_kw(obj))
