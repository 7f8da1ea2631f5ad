"""A ``PhaseCircuit`` written as an unbalanced YAML case (``mgflow convert FEEDER.dss --to
case.yaml``), in the keys ``mgflow.case.unbalanced`` reads, so that the case it writes solves to
the circuit's answer.

Large tables go to CSV files beside the YAML file (``<stem>.<table>.csv``), named relative to it:
the written directory holds the whole case. Lines' matrices become linecodes, one per distinct
set (per km: where a line's length unit is known, its data per that unit are rescaled to km). An
element the YAML case cannot hold yet (lines by geometry, reactors by matrices, a terminal whose
conductors the letters a b c n cannot name, ...) is refused with a CaseError naming it, never
dropped. OpenDSS's switches (their stub impedance unchanged) are written as ``switch: true``. The
buses of a centre-tapped secondary (``buses=[x.1 y.1.0 y.0.2]``) and those its lines reach are
written with the legs s1 s2 where every element on them reads the same on legs (else a b).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mgflow.case import schema
from mgflow.case.unbalanced import EARTH, EARTH_LETTER, LEGS, LETTER_OF, LOAD_MODELS
from mgflow.errors import CaseError, EnvironmentFaultError
from mgflow.phase import (
    Capacitor,
    LineGeometry,
    LineMatrices,
    Reactor,
    ShuntConnection,
    Transformer,
    Vsource,
    Winding,
    WireData,
    switch_line_matrices,
)
from mgflow.unbalanced.circuit import Branch, GridFormingUnit, Injection, PhaseCircuit, Regulator

CSV_ROWS = 40  # a table longer than this goes to a CSV file
Row = dict[str, Any]
LEG_OF = {1: LEGS[0], 2: LEGS[1], 4: "n"}  # a split-phase service bus's conductors by node number
_ON_LEGS = frozenset((EARTH, *LEG_OF))


def _split_components(circuit: PhaseCircuit) -> tuple[dict[str, str], set[str]]:
    """Each bus's group (buses joined by a branch other than a transformer share one, by its
    first bus) and the buses a centre-tapped secondary is on: one winding of a one-phase
    transformer from node 1 to the earth or n, another from there to node 2, on one bus."""
    group: dict[str, str] = {}

    def root(bus: str) -> str:
        while group.setdefault(bus, bus) != bus:
            group[bus] = group[group[bus]]  # path halving: a long feeder's chains stay short
            bus = group[bus]
        return bus

    centre_tapped: set[str] = set()
    for b in circuit.branches:
        first = root(b.terminals[0].bus)
        for t in b.terminals[1:]:
            other = root(t.bus)
            if not isinstance(b.model, Transformer):
                group[other] = first
        if isinstance(b.model, Transformer) and b.model.n_phases == 1:
            ends = {(t.bus, t.conductors) for t in b.terminals}
            centre_tapped |= {bus for bus, (k, m) in ends if k == 1 and m in (EARTH, 4) and (bus, (m, 2)) in ends}
    return {bus: root(bus) for bus in group}, centre_tapped


def _on_both_legs(b: Branch) -> bool:
    """A source, or a wye bank on nodes 1 and 2, the reader refuses on a split-phase service."""
    m = b.model
    wye = isinstance(m, (Capacitor, Reactor)) and m.conn is ShuntConnection.WYE
    return isinstance(m, Vsource) or (wye and {1, 2} <= set(b.terminals[0].conductors))


def split_buses(circuit: PhaseCircuit) -> frozenset[str]:
    """The buses written with the legs s1 s2: those of a group (``_split_components``) holding a
    centre-tapped secondary whose elements all read on legs as they were (nodes 1, 2, 4 and the
    earth alone, no source, no wye bank on both legs); every other bus keeps a b c n."""
    group, centre_tapped = _split_components(circuit)
    wanted = {group[bus] for bus in centre_tapped}
    for b in circuit.branches:
        on = [t for t in b.terminals if group[t.bus] in wanted]
        if on and (_on_both_legs(b) or any(set(t.conductors) - _ON_LEGS for t in on)):
            wanted -= {group[t.bus] for t in on}
    for inj in circuit.injections:
        for node in (n for p in inj.pieces for n in (p.node_from, p.node_to)):
            if node[1] not in _ON_LEGS:
                wanted.discard(group.get(node[0], node[0]))
    return frozenset(bus for bus, g in group.items() if g in wanted)


class _Writer:
    def __init__(self, circuit: PhaseCircuit) -> None:
        self.circuit = circuit
        self.buses: dict[str, set[int]] = {}
        self.linecodes: dict[tuple[Any, ...], Row] = {}
        self.wires: dict[WireData, Row] = {}
        self.geometries: dict[tuple[Any, ...], Row] = {}
        self.split = split_buses(circuit)
        self.xfmrcodes: dict[str, Row] = {}

    def refuse(self, what: str, table: str, name: str, key: str | None = None) -> CaseError:
        """The error for an element the YAML case cannot hold: named by its class and name."""
        message = f"{name}: {what}; it cannot be written to a YAML case yet"
        return CaseError(message, self.circuit.source, table, key=key)

    def _id(self, name: str, table: str) -> str:
        row_id = name.partition(".")[2] or name
        if "." in row_id or not row_id.strip():
            raise self.refuse(f"the id {row_id!r} is not a case id (no '.')", table, name, "id")
        return row_id

    def _names(self, bus: str) -> Mapping[int, str]:
        return LEG_OF if bus in self.split else LETTER_OF

    def _tokens(self, bus: str, conductors: Iterable[int], table: str, name: str, key: str = "phases") -> list[str]:
        names = self._names(bus)
        out = []
        for k in conductors:
            if k not in names:
                raise self.refuse(f"conductor {k} of bus {bus} is not one of a b c n (nodes 1-4)", table, name, key)
            self.buses.setdefault(bus, set()).add(k)
            out.append(names[k])
        return out

    def _letters(self, bus: str, conductors: Iterable[int], table: str, name: str, key: str = "phases") -> str:
        return "".join(self._tokens(bus, conductors, table, name, key))

    def _f_base(self, f_hz: float, table: str, name: str) -> None:
        if f_hz != self.circuit.base_frequency_hz:
            raise self.refuse(f"its base frequency {f_hz:g} Hz is not the circuit's", table, name, "f_hz")

    # --- branches ---------------------------------------------------------------------------

    def vsource(self, b: Branch, v: Vsource) -> Row:
        self._f_base(v.base_frequency_hz, "sources", b.name)
        bus, inner = b.terminals[0], b.terminals[1]
        if any(k != EARTH for k in inner.conductors):
            raise self.refuse("a source whose second terminal is not the earth", "sources", b.name, "bus")
        if any(z is not None for z in (v.puz1, v.puz0, v.puz2)):
            raise self.refuse("a source by per-unit impedances", "sources", b.name, "puz1")
        row: Row = {"id": self._id(b.name, "sources"), "bus": bus.bus}
        row["phases"] = self._letters(bus.bus, bus.conductors, "sources", b.name)
        row |= {"kind": "slack", "v_kv": v.basekv, "v_pu": v.pu, "angle_deg": v.angle_deg}
        row |= {"mvasc3_mva": v.mvasc3, "mvasc1_mva": v.mvasc1, "x1_r1": v.x1r1, "x0_r0": v.x0r0}
        row |= {"isc3_a": v.isc3_a, "isc1_a": v.isc1_a}
        for k, z in (("1", v.z1_ohm), ("0", v.z0_ohm), ("2", v.z2_ohm)):
            if z is not None:
                row |= {f"r{k}_ohm": z.real, f"x{k}_ohm": z.imag}
        return row

    def _matrix(self, m: np.ndarray, scale: float) -> list[list[float]]:
        """Rows of the lower triangle where the matrix is symmetric, else every row."""
        a = np.asarray(m, dtype=float) / scale
        n = a.shape[0]
        if np.array_equal(a, a.T):
            return [[float(a[i, j]) for j in range(i + 1)] for i in range(n)]
        return [[float(x) for x in a[i]] for i in range(n)]

    def _linecode(self, m: LineMatrices, scale: float) -> str:
        """The id of the linecode holding the line's data per km (written once per distinct set)."""
        arrays = (np.asarray(m.r_ohm_per_km), np.asarray(m.x_ohm_per_km), np.asarray(m.c_nf_per_km))
        key = (*(a.tobytes() for a in arrays), arrays[0].shape, m.earth, scale)
        if key not in self.linecodes:
            self.linecodes[key] = {
                "id": f"code{len(self.linecodes) + 1}",
                "r_matrix_ohm_per_km": self._matrix(arrays[0], scale),
                "x_matrix_ohm_per_km": self._matrix(arrays[1], scale),
                "c_matrix_nf_per_km": self._matrix(arrays[2], scale),
                "rg_ohm_per_km": m.earth.rg_ohm_per_km / scale,
                "xg_ohm_per_km": m.earth.xg_ohm_per_km / scale,
                "rho_ohm_m": m.earth.rho_ohm_m,
            }
        return str(self.linecodes[key]["id"])

    def line(self, b: Branch, m: LineMatrices) -> Row:
        self._f_base(m.base_frequency_hz, "lines", b.name)
        if _is_switch(b, m):
            return self._line_ends(b) | {"switch": True}
        # km per unit of the line's data: its length as written in km over its length in that unit
        scale = b.length_km / m.length_km if b.length_km and m.length_km > 0.0 else 1.0
        return self._line_ends(b) | {"length_km": m.length_km * scale, "linecode": self._linecode(m, scale)}

    def _line_ends(self, b: Branch) -> Row:
        """A line row's id, buses and the phases at each end (to_phases where they differ)."""
        one, two = b.terminals
        phases = self._letters(one.bus, one.conductors, "lines", b.name)
        to_phases = self._letters(two.bus, two.conductors, "lines", b.name, "to_phases")
        row: Row = {"id": self._id(b.name, "lines"), "from": one.bus, "to": two.bus, "phases": phases}
        if to_phases != phases:
            row["to_phases"] = to_phases
        return row

    def _wire(self, w: WireData) -> str:
        if w not in self.wires:
            self.wires[w] = {"id": f"wire{len(self.wires) + 1}", "gmr_m": w.gmr_m, "radius_m": w.radius_m,
                             "rdc_ohm_per_km": w.rdc_ohm_per_km, "rac_ohm_per_km": w.rac_ohm_per_km,
                             "capradius_m": w.capradius_m}  # fmt: skip
        return str(self.wires[w]["id"])

    def geometry_line(self, b: Branch, g: LineGeometry) -> Row:
        if g.cables:
            raise self.refuse("a line of concentric-neutral cables", "lines", b.name, "geometry")
        key = (g.wires, g.x_m, g.h_m, g.n_phases, g.kron_neutrals)
        if key not in self.geometries:
            self.geometries[key] = {
                "id": f"geometry{len(self.geometries) + 1}", "wires": [self._wire(w) for w in g.wires],
                "x_m": list(g.x_m), "h_m": list(g.h_m), "n_phases": g.n_phases,
                "kron_neutrals": "yes" if g.kron_neutrals else "no",
            }  # fmt: skip
        row = self._line_ends(b) | {"length_km": g.length_km, "geometry": self.geometries[key]["id"]}
        return row | {"rho_ohm_m": g.rho_ohm_m, "earth_model": g.earth_model.value}

    def transformer(self, b: Branch, t: Transformer) -> Row:
        self._f_base(t.base_frequency_hz, "transformers", b.name)
        if t.xrconst:
            raise self.refuse("a transformer with xrconst", "transformers", b.name, "xrconst")
        row: Row = {"id": self._id(b.name, "transformers"), "n_phases": t.n_phases}
        for k, (w, end) in enumerate(zip(t.windings, b.terminals, strict=True), start=1):
            key = f"w{k}.phases"
            phases, other = end.conductors[: t.n_phases], end.conductors[t.n_phases]
            if EARTH in phases and (t.n_phases > 1 or other == EARTH):
                raise self.refuse(f"a winding with a phase conductor on the earth ({end.conductors})", "transformers",
                                  b.name, key)  # fmt: skip
            # a one-phase winding from the earth to a phase (a split-phase secondary's second half)
            letters = "".join(EARTH_LETTER if k == EARTH else self._letters(end.bus, (k,), "transformers", b.name, key)
                              for k in phases)  # fmt: skip
            if other != EARTH:
                letters += self._letters(end.bus, (other,), "transformers", b.name, key)
            row[f"w{k}"] = {"bus": end.bus, "phases": letters} | _winding_data(w)
        return row | _transformer_data(t) | {"lead_lag": "lead" if t.hv_leads_lv else "lag"}

    def coded_transformer(self, b: Branch, t: Transformer) -> Row:
        """A transformer's row naming its xfmrcode and giving only what differs from the code
        (the full row where its windings are not the code's or a key cannot say the difference)."""
        row = self.transformer(b, t)
        code = b.xfmrcode
        if code is None or len(code.model.windings) != len(t.windings):
            return row
        self._f_base(code.model.base_frequency_hz, "xfmrcodes", f"XfmrCode.{code.name}")
        code_id = self._id(f"XfmrCode.{code.name}", "xfmrcodes")
        if code_id not in self.xfmrcodes:
            windings = {f"w{k}": _winding_data(w) for k, w in enumerate(code.model.windings, start=1)}
            data = {"id": code_id, "n_phases": code.model.n_phases} | windings | _transformer_data(code.model)
            self.xfmrcodes[code_id] = data
        own = _overrides(row, self.xfmrcodes[code_id])
        return row if own is None else {"id": row["id"], "xfmrcode": code_id} | own

    def _shunt(self, b: Branch, table: str, n: int, conn: ShuntConnection, kv: float, kvar: float) -> Row:
        one = b.terminals[0]
        row: Row = {"id": self._id(b.name, table), "bus": one.bus, "conn": conn.value, "kvar": kvar, "v_kv": kv}
        if EARTH in one.conductors:
            raise self.refuse(f"a phase conductor on the earth ({one.conductors})", table, b.name, "phases")
        row["phases"] = self._letters(one.bus, one.conductors, table, b.name)
        if conn is ShuntConnection.DELTA:
            if n not in (1, 3):
                raise self.refuse(f"a delta bank of {n} phases", table, b.name, "phases")
            return row
        two = b.terminals[1]
        if two.bus != one.bus or two.conductors != one.conductors:
            if set(two.conductors) == {EARTH}:
                return row
            if len(set(two.conductors)) == 1 and two.bus == one.bus and two.conductors[0] == 4:
                return row | {"phases": row["phases"] + "n"}
            if table == "reactors" and two.conductors == one.conductors:
                self._letters(two.bus, two.conductors, table, b.name, "to")
                return row | {"to": two.bus}
        raise self.refuse(f"a wye bank ending on {two.bus} {two.conductors}", table, b.name, "phases")

    def capacitor(self, b: Branch, c: Capacitor) -> Row:
        self._f_base(c.base_frequency_hz, "capacitors", b.name)
        if c.c_uf is not None:
            raise self.refuse("a capacitor by its capacitance", "capacitors", b.name, "c_uf")
        row = self._shunt(b, "capacitors", c.n_phases, c.conn, c.kv, c.kvar)
        return row | {"r_ohm": c.r_ohm, "xl_ohm": c.xl_ohm}

    def reactor(self, b: Branch, r: Reactor) -> Row:
        self._f_base(r.base_frequency_hz, "reactors", b.name)
        row = self._shunt(b, "reactors", r.n_phases, r.conn, r.kv, r.kvar)
        return row | {"r_ohm": r.r_ohm, "x_ohm": r.x_ohm, "rp_ohm": r.rp_ohm}

    # --- injections -------------------------------------------------------------------------

    def _units(self, inj: Injection, table: str) -> tuple[Row, list[str]]:
        """The row's bus, phases, conn and v_kv, and the name of each unit (wye: its phase;
        delta: its pair), from the injection's pieces."""
        buses = {p.node_from[0] for p in inj.pieces} | {p.node_to[0] for p in inj.pieces}
        if len(buses) != 1 or not inj.pieces:
            raise self.refuse(f"units on {len(buses)} buses", table, inj.name, "bus")
        bus = buses.pop()
        froms = [p.node_from[1] for p in inj.pieces]
        tos = [p.node_to[1] for p in inj.pieces]
        n = len(inj.pieces)
        row: Row = {"id": self._id(inj.name, table), "bus": bus}
        star = tos[0]
        wye = len(set(tos)) == 1 and star not in froms and (star in (EARTH, 4) or n > 1)
        if wye and star in (EARTH, 4) and len(set(froms)) == n and EARTH not in froms:
            tokens = self._tokens(bus, froms, table, inj.name)
            neutral = self._letters(bus, (star,), table, inj.name) if star != EARTH else ""
            row |= {"phases": "".join(tokens) + neutral, "conn": "wye"}
            # the reader's unit voltage: half of v_kv on both legs (antiphase), else OpenDSS's
            per_unit = 2.0 if set(tokens) == set(LEGS) else math.sqrt(3.0) if n in (2, 3) else 1.0
            return row | {"v_kv": inj.v_base_v / 1000.0 * per_unit}, tokens
        ring = [*froms, tos[-1]] if tos[-1] != froms[0] else froms
        chained = all(tos[k] == froms[k + 1] for k in range(n - 1))
        if not chained or EARTH in ring or len(set(ring)) != len(ring) or len(ring) > 3:
            raise self.refuse(f"units between nodes {list(zip(froms, tos, strict=True))}", table, inj.name, "phases")
        letters = self._letters(bus, ring, table, inj.name)
        units = [self._letters(bus, (f, t), table, inj.name) for f, t in zip(froms, tos, strict=True)]
        return row | {"phases": letters, "conn": "delta", "v_kv": inj.v_base_v / 1000.0}, units

    @staticmethod
    def _powers(values: list[float], units: list[str], per_phase: bool) -> float | dict[str, float]:
        if not per_phase and len(set(values)) == 1:
            return values[0] * len(values) / 1000.0
        return {u: v / 1000.0 for u, v in zip(units, values, strict=True)}

    def injection(self, inj: Injection) -> tuple[str, Row]:
        from mgflow.unbalanced.dss_loads import GENERATOR_PQ

        if inj.kind is GENERATOR_PQ:
            table, sign = "sources", -1.0
        elif LOAD_MODELS.get(inj.kind.name) is inj.kind:
            table, sign = "loads", 1.0
        else:
            raise self.refuse(f"an injection of kind {inj.kind.name}", "loads", inj.name, "model")
        row, units = self._units(inj, table)
        # the units of an open delta are told by the pairs its per-phase powers name
        per_phase = row["conn"] == "delta" and len(units) == 2 and len(row["phases"]) == 3
        row["p_kw"] = self._powers([sign * p.p_w for p in inj.pieces], units, per_phase)
        row["q_kvar"] = self._powers([sign * p.q_var for p in inj.pieces], units, per_phase)
        if table == "sources":
            vmin, vmax = inj.parameters
            return table, {**row, "kind": "pq", "model": "opendss_generator", "vminpu": vmin, "vmaxpu": vmax}
        row["model"] = inj.kind.name
        return table, row | dict(zip(inj.kind.parameters, inj.parameters, strict=True))

    def regulator(self, r: Regulator, transformer_ids: Mapping[str, str]) -> Row:
        if isinstance(r.pt_phase, int) and r.pt_phase > 2:
            raise self.refuse(f"pt_phase {r.pt_phase + 1}", "regulators", r.name, "pt_phase")
        pt = r.pt_phase if isinstance(r.pt_phase, str) else str(r.pt_phase + 1)
        row: Row = {"id": self._id(f"RegControl.{r.name}", "regulators"), "transformer": transformer_ids[r.transformer]}
        row |= {"winding": r.winding + 1, "tap_winding": r.tap_winding + 1, "vreg_v": r.vreg_v, "band_v": r.band_v}
        row |= {"pt_ratio": r.pt_ratio, "ct_primary_a": r.ct_primary_a, "ldc_r_ohm": r.ldc_ohm.real}
        row |= {"ldc_x_ohm": r.ldc_ohm.imag, "delay_s": r.delay_s, "max_tap_change": r.max_tap_change}
        return row | {"pt_phase": pt, "tap_step_pu": r.step_pu, "min_tap_pu": r.min_tap_pu, "max_tap_pu": r.max_tap_pu}

    def unit(self, u: GridFormingUnit) -> Row:
        """A dgs row: its laws' settings, on its three phases, and the keys it kept as written."""
        row: Row = {"id": self._id(u.name, "dgs"), "bus": u.terminal.bus,
                    "phases": self._letters(u.terminal.bus, u.terminal.conductors, "dgs", u.name),
                    "control": u.kind.name, "kp": u.kp_rad_s_w, "kq": u.kq_v_var, "v_set_pu": u.v_set_pu,
                    "p_set_kw": u.p_set_w / 1e3, "q_set_kvar": u.q_set_var / 1e3, "v_kv": u.v_base_v / 1e3}  # fmt: skip
        return row | dict(u.kept)

    def data(self) -> dict[str, Any]:
        tables: dict[str, list[Row]] = {name: [] for name in ("sources", "lines", "transformers", "loads")}
        tables |= {"capacitors": [], "reactors": []}
        for b in self.circuit.branches:
            m = b.model
            if isinstance(m, Vsource):
                tables["sources"].append(self.vsource(b, m))
            elif isinstance(m, LineMatrices):
                tables["lines"].append(self.line(b, m))
            elif isinstance(m, LineGeometry):
                tables["lines"].append(self.geometry_line(b, m))
            elif isinstance(m, Transformer):
                tables["transformers"].append(self.coded_transformer(b, m))
            elif isinstance(m, Capacitor):
                tables["capacitors"].append(self.capacitor(b, m))
            elif isinstance(m, Reactor):
                tables["reactors"].append(self.reactor(b, m))
            else:
                table = "lines" if type(m).__name__.startswith("Line") else "reactors"
                raise self.refuse(f"a {type(m).__name__} element", table, b.name, "model")
        for inj in self.circuit.injections:
            table, row = self.injection(inj)
            tables[table].append(row)
        ids = {b.name.partition(".")[2].lower(): b.name.partition(".")[2] for b in self.circuit.branches}
        regulators = [self.regulator(r, ids) for r in self.circuit.regulators]
        for name, rows in tables.items():
            _refuse_clashes(self.circuit.source, name, rows)
        buses = [
            {"id": bus, "phases": "".join(self._names(bus)[k] for k in sorted(ks))} for bus, ks in self.buses.items()
        ]
        base: Row = {"f_hz": self.circuit.base_frequency_hz}
        if self.circuit.voltage_bases_kv:
            base["v_bases_kv"] = list(self.circuit.voltage_bases_kv)
        data: dict[str, Any] = {"mgflow": 1, "name": self.circuit.name, "base": base, "buses": buses}
        data["linecodes"] = list(self.linecodes.values())
        data["wires"] = list(self.wires.values())
        data["line_geometries"] = list(self.geometries.values())
        data["xfmrcodes"] = list(self.xfmrcodes.values())
        data |= tables
        data["regulators"] = regulators
        data["dgs"] = [self.unit(u) for u in self.circuit.units]
        if self.circuit.secondary is not None:
            data["secondary"] = dict(self.circuit.secondary.written)
        return {k: _pruned(v) for k, v in data.items() if v != []}


def _is_switch(b: Branch, m: LineMatrices) -> bool:
    """OpenDSS's switch (switch=yes: no length along the feeder) whose data are still its stub
    (no impedance written after it but the stub's own): the model ``switch: true`` reads, to the bit."""
    if b.length_km != 0.0:
        return False
    stub = switch_line_matrices(m.n_conductors, m.base_frequency_hz)
    pairs = (
        (m.r_ohm_per_km, stub.r_ohm_per_km),
        (m.x_ohm_per_km, stub.x_ohm_per_km),
        (m.c_nf_per_km, stub.c_nf_per_km),
    )
    return m.length_km == stub.length_km and m.earth == stub.earth and all(np.array_equal(a, s) for a, s in pairs)


def _winding_data(w: Winding) -> Row:
    """A winding's data, as a transformers row's and an xfmrcodes row's winding holds them."""
    return {"conn": w.conn.value, "kv": w.kv, "kva": w.kva, "pct_r": w.pct_r, "tap_pu": w.tap_pu,
            "rneut_ohm": w.rneut_ohm, "xneut_ohm": w.xneut_ohm}  # fmt: skip


def _transformer_data(t: Transformer) -> Row:
    """A transformer's reactances and losses, as a transformers row and an xfmrcodes row hold them."""
    return {"xhl_pct": t.xhl_pct, "xht_pct": t.xht_pct, "xlt_pct": t.xlt_pct, "noloadloss_pct": t.pct_noloadloss,
            "imag_pct": t.pct_imag, "ppm_antifloat": t.ppm_antifloat}  # fmt: skip


def _overrides(row: Mapping[str, Any], code: Mapping[str, Any]) -> Row | None:
    """The row's keys that differ from its code's (each of its windings' bus and phases kept);
    None where the row leaves a key absent that the code gives (no key says 'absent')."""
    out: Row = {}
    for key, value in row.items():
        if key == "id":
            continue
        if isinstance(value, Mapping):
            inner = _overrides(value, code[key])
            if inner is None:
                return None
            out[key] = {"bus": value["bus"], "phases": value["phases"]} | inner
        elif key not in code or value != code[key]:
            if value is None:
                return None
            out[key] = value
    return out


def _refuse_clashes(source: str, table: str, rows: list[Row]) -> None:
    seen: set[str] = set()
    for row in rows:
        folded = str(row["id"]).lower()
        if folded in seen:
            raise CaseError(f"two elements written to {table} are both {row['id']!r}", source, table, row["id"], "id")
        seen.add(folded)


def _pruned(value: Any) -> Any:
    """Absent (None) keys dropped, numpy and Python floats as plain floats."""
    if isinstance(value, Mapping):
        return {k: _pruned(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_pruned(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value)
    return value


def case_data(circuit: PhaseCircuit) -> dict[str, Any]:
    """The circuit as an unbalanced case's data (every table inline)."""
    return _Writer(circuit).data()


def _flat(row: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in row.items():
        if isinstance(value, Mapping):
            out |= _flat(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = value
    return out


def _cell(value: Any) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def _write_csv(path: Path, rows: list[Row]) -> None:
    flat = [_flat(r) for r in rows]
    columns = list(dict.fromkeys(k for r in flat for k in r))
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        writer.writerows([_cell(r[c]) if c in r else "" for c in columns] for r in flat)


def _split(data: dict[str, Any], path: Path, csv_rows: int) -> dict[Path, list[Row]]:
    """The tables longer than ``csv_rows`` by the CSV file they go to, named in ``data`` instead."""
    to_csv: dict[Path, list[Row]] = {}
    for table in schema.UNBALANCED_CSV_TABLES:
        rows = data.get(table)
        if rows and len(rows) > csv_rows:
            csv_path = path.with_name(f"{path.stem}.{table}.csv")
            to_csv[csv_path] = rows
            data[table] = csv_path.name
    return to_csv


def planned_files(circuit: PhaseCircuit, path: str | Path, csv_rows: int = CSV_ROWS) -> list[Path]:
    """The files ``write_case`` would write (an element it cannot write is refused here too)."""
    path = Path(path)
    return [path, *_split(case_data(circuit), path, csv_rows)]


def _why(error: OSError, path: Path) -> str:
    """What stopped the writing, naming the file or folder it happened at where that is another."""
    reason = "a file is there, not a folder" if isinstance(error, FileExistsError) else error.strerror or str(error)
    at = error.filename
    return reason if at is None or Path(at) == path else f"{at}: {reason}"


def write_case(circuit: PhaseCircuit, path: str | Path, csv_rows: int = CSV_ROWS) -> list[Path]:
    """Write the circuit as an unbalanced YAML case at ``path``, its tables longer than
    ``csv_rows`` as CSV files beside it; the files written, the YAML file first."""
    path = Path(path)
    data = case_data(circuit)
    to_csv = _split(data, path, csv_rows)
    head = [f"# {circuit.name}: converted from {circuit.source} by mgflow convert"]
    head += [f"# note: {note}" for note in circuit.notes]
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120, allow_unicode=True)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        for csv_path, rows in to_csv.items():
            _write_csv(csv_path, rows)
        path.write_text("\n".join(head) + "\n" + text, encoding="utf-8")
    except OSError as error:
        raise EnvironmentFaultError(f"cannot write {path}: {_why(error, path)}") from None
    return [path, *to_csv]
