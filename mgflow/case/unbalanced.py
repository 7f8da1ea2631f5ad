"""Unbalanced YAML cases (``schema.UNBALANCED_CASE``) as a ``PhaseCircuit``, the typed circuit an
OpenDSS script also becomes (``mgflow.unbalanced.from_dss``), so that both are solved, reported
and regulated by the same code.

Terminals name their conductors by the tokens of their bus's phases, in the element's own
order (a, b, c; n the bus's explicit neutral), which land on OpenDSS's node numbers 1, 2, 3, 4;
a wye element without an ``n`` has its neutral on the earth (node 0), as OpenDSS's ``bus.1.2.3``.
A split-phase service's bus has the legs s1, s2 of its centre-tapped transformer instead of
a b c (nodes 1 and 2, as OpenDSS's 8500-node feeder numbers them; n its explicit centre tap):
its two legs are in antiphase, so a wye element on both of them has half their voltage per unit.
Elements are named ``<Class>.<id>`` as OpenDSS names them (``Line.L1``, ``Transformer.reg1``),
ids being unique per table as OpenDSS's names are per class.

A case is unbalanced when it holds a key the balanced tables lack (``unbalanced_key``); every
other case is read by ``mgflow.case.reader`` exactly as before.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from mgflow.case import schema
from mgflow.case.reader import coerce_case, read_csv_table
from mgflow.case.yamlfile import load_yaml
from mgflow.dynamics.parameters import unit_dynamics
from mgflow.errors import CaseError
from mgflow.kinds import UNIT_KINDS
from mgflow.kinds.base import LoadKind
from mgflow.kinds.sequence_impedance import unit_admittance_pu
from mgflow.phase import (
    Capacitor,
    EarthModel,
    EarthReturn,
    LineGeometry,
    LineMatrices,
    LineSequence,
    Reactor,
    ShuntConnection,
    Transformer,
    Vsource,
    Winding,
    WindingConnection,
    WireData,
    geometry_line_yprim,
    line_yprim,
    matrix_from_lower_triangle,
    sequence_line_matrices,
    switch_line_matrices,
)
from mgflow.phase.transforms import unit_voltage_v
from mgflow.unbalanced.circuit import (
    Branch,
    GridFormingUnit,
    Injection,
    Node,
    PhaseCircuit,
    Piece,
    Regulator,
    SecondaryControl,
    Terminal,
    XfmrCode,
)

LETTER_OF = {1: "a", 2: "b", 3: "c", 4: "n"}  # a bus's conductors by OpenDSS's node numbers
LEGS = ("s1", "s2")  # a split-phase service's legs, nodes 1 and 2 (OpenDSS's y.1.0 y.0.2)
CONDUCTOR_OF = {letter: number for number, letter in LETTER_OF.items()} | dict(zip(LEGS, (1, 2), strict=True))
EARTH = 0
EARTH_LETTER = "0"  # a winding's end on the earth, written where it comes first (OpenDSS's bus.0.2)
_THREE_PHASE = ("a", "b", "c")
_BUS_TOKENS = (*_THREE_PHASE, "n", *LEGS)
_TOKEN = re.compile(r"\s*(s1|s2|[abcn0])")
Phases = tuple[str, ...]  # a phase string's tokens: "s1s2n" -> ("s1", "s2", "n")
LOAD_MODELS: Mapping[str, LoadKind] = schema.UNBALANCED_LOAD_MODELS

_UNIT_KEPT = ("filter", "gains", "power_filter_hz", "s_max_kva")  # a unit's keys the power flow reads no law of
_NEW_TABLES = (
    "network", "disable", "linecodes", "wires", "line_geometries", "xfmrcodes", "transformers", "capacitors",
    "reactors", "regulators",
)  # fmt: skip
_SHARED_TABLES = ("buses", "lines", "loads", "sources", "dgs")
_MATRIX_KEYS = ("r_matrix_ohm_per_km", "x_matrix_ohm_per_km", "c_matrix_nf_per_km")
_SEQUENCE_KEYS = ("r1_ohm_per_km", "x1_ohm_per_km", "r0_ohm_per_km", "x0_ohm_per_km", "c1_nf_per_km", "c0_nf_per_km")
_EARTH_KEYS = ("rg_ohm_per_km", "xg_ohm_per_km", "rho_ohm_m")
# An xfmrcodes row's keys outside its windings, each a transformers row's key of the same meaning.
_CODE_KEYS = tuple(k.name for k in schema.XFMRCODES.keys if k.kind != schema.GROUP and k.name != "id")
_WINDING_KEYS = tuple(k.name for k in schema.XFMRCODES.child("w1").keys)


def _keys_of_kind(kind: str) -> frozenset[str]:
    """The sources' keys of one kind, as the schema says them ("slack: ...", "pq: ..." docs)."""
    keys = schema.UNBALANCED_CASE.child("sources").keys
    own = (k.name for k in keys if k.doc.startswith((f"{kind}:", f"{kind},")))
    return frozenset(own) - {"kind"}


# Each kind's own keys (a key of neither is every source's: id, bus, phases, kind, v_kv).
_KIND_KEYS: Mapping[str, frozenset[str]] = {kind: _keys_of_kind(kind) for kind in ("slack", "pq")}


def _new_keys(table: str) -> frozenset[str]:
    """The keys of an unbalanced table that its balanced namesake lacks."""
    return frozenset(k.name for k in schema.UNBALANCED_CASE.child(table).keys) - {
        k.name for k in schema.table(table).keys
    }


def unbalanced_key(data: Mapping[str, Any]) -> str | None:
    """The first key that makes a case's data unbalanced (``transformers``, ``buses[].phases``,
    ``loads[].p_kw`` as a per-phase mapping, ...), or None for a balanced case."""
    for name in _NEW_TABLES:
        if data.get(name) is not None:
            return name
    base = data.get("base")
    if isinstance(base, Mapping) and "v_bases_kv" in base:
        return "base.v_bases_kv"
    for table in _SHARED_TABLES:
        rows = data.get(table)
        if not isinstance(rows, (list, tuple)):
            continue
        new = _new_keys(table)
        for row in rows:
            if not isinstance(row, Mapping):
                continue
            found = sorted(new & set(row))
            if found:
                return f"{table}[].{found[0]}"
            mapped = [k for k in ("p_kw", "q_kvar") if isinstance(row.get(k), Mapping)]
            if mapped:
                return f"{table}[].{mapped[0]}"
    return None


def load_case_data(path: Path, source: str) -> dict[str, Any]:
    """A case file's data with every table given as a CSV file read in."""
    data = load_yaml(path, "the case file", source)
    if not isinstance(data, Mapping):
        raise CaseError("a case file must be a YAML mapping (key: value) at the top level", source)
    data = dict(data)
    for name in (*schema.CSV_TABLES, *schema.UNBALANCED_CSV_TABLES):
        if isinstance(data.get(name), str):
            data[name] = read_csv_table(path.parent / data[name], name, source)
    return data


def read_unbalanced(path: str | Path) -> PhaseCircuit:
    """The phase circuit of an unbalanced YAML case file."""
    path = Path(path)
    source = str(path)
    return circuit_from_data(load_case_data(path, source), source)


def circuit_from_data(data: Mapping[str, Any], source: str) -> PhaseCircuit:
    """The phase circuit of an unbalanced case's data (CSV tables read in), on its network
    script's circuit where it names one."""
    checked = coerce_case(data, source, schema.UNBALANCED_CASE)
    network = None if checked.get("network") is None else _network(checked, data, source)
    return _Reader(checked, data, source, network).circuit()


def _network(checked: Mapping[str, Any], raw: Mapping[str, Any], source: str) -> PhaseCircuit:
    """The network script's circuit with the disabled elements taken out; a base frequency the
    case gives must be the script's."""
    from mgflow.dss import read_dss
    from mgflow.unbalanced.from_dss import phase_circuit

    script = Path(source).parent / checked["network"]
    if not script.is_file():
        raise CaseError(f"{checked['network']!r} (read as {script}): no such OpenDSS script", source, "network")
    circuit = phase_circuit(read_dss(script))
    given_f = (raw.get("base") or {}).get("f_hz")
    if given_f is not None and float(checked["base"]["f_hz"]) != circuit.base_frequency_hz:
        raise CaseError(f"{checked['base']['f_hz']:g} Hz: the network script's base frequency is "
                        f"{circuit.base_frequency_hz:g} Hz", source, "base", None, "f_hz")  # fmt: skip
    wanted = {name.lower(): name for name in checked.get("disable") or []}
    names = {b.name.lower() for b in circuit.branches} | {i.name.lower() for i in circuit.injections}
    names |= {f"regcontrol.{r.name.lower()}" for r in circuit.regulators}
    unknown = [name for folded, name in wanted.items() if folded not in names]
    if unknown:
        raise CaseError(f"{unknown[0]!r} is not an element of the network script", source, "disable", None, unknown[0])
    branches = tuple(b for b in circuit.branches if b.name.lower() not in wanted)
    regulators = tuple(r for r in circuit.regulators if f"regcontrol.{r.name.lower()}" not in wanted)
    kept = {b.name.partition(".")[2].lower() for b in branches}
    orphan = next((r for r in regulators if r.transformer not in kept), None)
    if orphan is not None:
        raise CaseError(f"RegControl.{orphan.name} taps a disabled transformer ({orphan.transformer}): disable it "
                        "too", source, "disable")  # fmt: skip
    injections = tuple(i for i in circuit.injections if i.name.lower() not in wanted)
    return replace(circuit, branches=branches, injections=injections, regulators=regulators)


def phase_tokens(text: str) -> Phases | None:
    """The conductors a phase string names, each a token of a b c n s1 s2 or 0 (the earth),
    spaces between them optional ("abcn", "s1s2", "s1 s2 n"); None where it holds anything else."""
    tokens, at, end = [], 0, len(text.rstrip())
    while at < end:
        match = _TOKEN.match(text, at)
        if match is None:
            return None
        tokens.append(match.group(1))
        at = match.end()
    return tuple(tokens)


def _text(phases: Phases) -> str:
    """Tokens as a phase string ("aab", "s1s2"), for messages and per-phase mapping keys."""
    return "".join(phases)


def _without_n(phases: Phases) -> Phases:
    return tuple(x for x in phases if x != "n")


def _on_both_legs(phases: Phases) -> bool:
    """A wye element whose units are on both legs of a split-phase service: in antiphase, the
    voltage between them is twice each unit's (three-phase's sqrt 3 does not apply)."""
    return set(phases) == set(LEGS)


def _winding_model(w: Mapping[str, Any]) -> Winding:
    """A winding group's data (a transformers row's, an xfmrcodes row's) as its model."""
    conn = WindingConnection(w["conn"])
    return Winding(conn, w["kv"], w["kva"], w["pct_r"], w["tap_pu"], w["rneut_ohm"], w["xneut_ohm"])


def _transformer_model(row: Mapping[str, Any], windings: tuple[Winding, ...], lead: bool, f_hz: float) -> Transformer:
    """A transformers (or xfmrcodes) row's data as its model, on its windings."""
    return Transformer(
        windings, int(row["n_phases"]), row["xhl_pct"], row["xht_pct"], row["xlt_pct"], row["noloadloss_pct"],
        row["imag_pct"], row["ppm_antifloat"], lead, False, f_hz,
    )  # fmt: skip


def _network_buses(circuit: PhaseCircuit) -> dict[str, Phases]:
    """Each bus of a network script by the conductors its elements land on (1, 2, 3 as a, b, c;
    4 as n), for the case's own elements to name."""
    conductors: dict[str, set[int]] = {}
    for terminal in (t for b in circuit.branches for t in b.terminals):
        conductors.setdefault(terminal.bus, set()).update(terminal.conductors)
    for piece in (p for i in circuit.injections for p in i.pieces):
        for bus, k in (piece.node_from, piece.node_to):
            conductors.setdefault(bus, set()).add(k)
    return {bus: tuple(LETTER_OF[k] for k in sorted(ks) if k in LETTER_OF) for bus, ks in conductors.items()}


def _delta_ring(phases: Phases) -> list[Phases]:
    """A delta element's units: the pair of two phases, or the ring's three pairs."""
    return [phases] if len(phases) == 2 else [(phases[k], phases[(k + 1) % 3]) for k in range(3)]


class _Reader:
    """One case's tables as typed elements; errors name the file, table, row and key."""

    def __init__(
        self, checked: Mapping[str, Any], raw: Mapping[str, Any], source: str, network: PhaseCircuit | None = None
    ) -> None:
        self.checked, self.raw, self.source, self.network = checked, raw, source, network
        self._raw_by_id: dict[str, dict[str, Mapping[str, Any]]] = {}
        base = checked["base"]
        self.f_hz: float = base["f_hz"] if network is None else network.base_frequency_hz
        self.v_kv: float | None = base["v_kv"]
        self.buses: dict[str, Phases] = {} if network is None else _network_buses(network)
        if network is None and not self._rows("buses"):
            raise self.error("required key missing (an unbalanced case's buses, unless a network gives them)",
                             "buses")  # fmt: skip
        for row in self._rows("buses"):
            phases = self._check_letters(row["phases"], _BUS_TOKENS, "buses", row["id"], "phases", distinct=True)
            self._refuse_mixed(phases, "buses", row["id"], "phases", "a bus holds")
            self.buses[row["id"]] = phases
        self.linecodes = {row["id"]: row for row in self._rows("linecodes")}
        self.wires = {row["id"]: self._wire(row) for row in self._rows("wires")}
        self.geometries = {row["id"]: row for row in self._rows("line_geometries")}
        self.xfmrcodes = {row["id"]: row for row in self._rows("xfmrcodes")}
        self.coded: dict[str, XfmrCode] = {}  # each code used, modelled once

    def error(self, message: str, table: str, row: str | None = None, key: str | None = None) -> CaseError:
        return CaseError(message, self.source, table, row, key)

    def _rows(self, table: str) -> list[dict[str, Any]]:
        rows: list[dict[str, Any]] = self.checked.get(table) or []
        seen: set[str] = set()
        for row in rows:
            folded = str(row["id"]).lower()
            if folded in seen:
                raise self.error(f"id {row['id']!r} is given twice in {table}", table, row["id"], "id")
            seen.add(folded)
        return rows

    def _raw_row(self, table: str, row_id: str) -> Mapping[str, Any]:
        """The row as written (before defaults), to tell a key given from a default: the
        table's rows by id gathered once (a search per row was quadratic: 1.9 s of the 8500-node
        conversion's read back)."""
        if table not in self._raw_by_id:
            self._raw_by_id[table] = {}
            for r in self.raw.get(table) or []:
                self._raw_by_id[table].setdefault(str(r.get("id")), r)
        return self._raw_by_id[table][row_id]

    def _check_letters(
        self, letters: str | Phases, allowed: Phases, table: str, row: str, key: str, distinct: bool
    ) -> Phases:
        """The tokens of a phase string (or tokens already), each one of ``allowed``."""
        tokens = phase_tokens(letters) if isinstance(letters, str) else letters
        if tokens is None or set(tokens) - set(allowed) or not tokens or (distinct and len(set(tokens)) != len(tokens)):
            shown = letters if isinstance(letters, str) else _text(letters)
            raise self.error(
                f"{shown!r}: expected {'distinct ' if distinct else ''}conductors of {' '.join(allowed)}",
                table,
                row,
                key,
            )
        return tokens

    def _refuse_mixed(self, phases: Phases, table: str, row: str, key: str, what: str) -> None:
        """Phases a b c and a split-phase service's legs s1 s2 are not conductors of one bus
        (both are nodes 1 and 2), nor the two ends of one conductor."""
        if set(phases) & set(_THREE_PHASE) and set(phases) & set(LEGS):
            message = f"{_text(phases)!r}: {what} phases a b c or the legs s1 s2 of a split-phase service, not both"
            raise self.error(message, table, row, key)

    def _bus(self, bus: str, table: str, row: str, key: str) -> Phases:
        if bus not in self.buses:
            raise self.error(f"bus {bus!r} is not in buses", table, row, key)
        return self.buses[bus]

    def _letters(
        self,
        row: Mapping[str, Any],
        table: str,
        bus_key: str,
        key: str,
        given: str | Phases | None,
        earth: bool = False,
    ) -> Phases:
        """An element's conductors at one terminal: as given (each one of its bus's phases, or
        with ``earth`` also 0 for the earth), else its bus's."""
        row_id = row["id"]
        bus_phases = self._bus(row[bus_key], table, row_id, bus_key)
        given = bus_phases if given is None else given
        allowed = (*_BUS_TOKENS, EARTH_LETTER) if earth else _BUS_TOKENS
        letters = self._check_letters(given, allowed, table, row_id, key, distinct=False)
        missing = sorted(set(letters) - set(bus_phases) - {EARTH_LETTER})
        if missing:
            raise self.error(
                f"phase {', '.join(missing)} is not one of bus {row[bus_key]!r}'s phases ({_text(bus_phases)})",
                table,
                row_id,
                key,
            )
        return letters

    def _kv(self, row: Mapping[str, Any], table: str, key: str = "v_kv") -> float:
        kv = row[key] if row[key] is not None else self.v_kv
        if kv is None:
            raise self.error("no rated voltage: give v_kv here or base.v_kv", table, row["id"], key)
        return float(kv)

    # --- branches ---------------------------------------------------------------------------

    def _line_model(
        self, data: Mapping[str, Any], n: int, length_km: float, table: str, row_id: str, line_id: str
    ) -> LineMatrices:
        """The line's matrices from ``data``, the row ``table[row_id]`` (the line's own, or its
        linecode's: errors name the row holding the data, and the line using it)."""
        used_by = "" if table == "lines" else f", used by line {line_id!r}"
        earth = EarthReturn(data["rg_ohm_per_km"], data["xg_ohm_per_km"], data["rho_ohm_m"])
        by_matrix = [k for k in _MATRIX_KEYS if data.get(k) is not None]
        by_sequence = [k for k in _SEQUENCE_KEYS if data.get(k) is not None]
        if by_matrix and by_sequence:
            message = f"give phase matrices or sequence data, not both{used_by}"
            raise self.error(message, table, row_id, by_sequence[0])
        if by_matrix:
            mats = []
            for key in _MATRIX_KEYS:
                if data.get(key) is None:
                    if key != "c_matrix_nf_per_km":
                        raise self.error(f"{key} is required beside {by_matrix[0]}{used_by}", table, row_id, key)
                    mats.append(np.zeros((n, n)))
                    continue
                try:
                    mats.append(matrix_from_lower_triangle(data[key], n))
                except ValueError as exc:
                    raise self.error(f"{exc}: line {line_id!r} has {n} conductor(s)", table, row_id, key) from None
            return LineMatrices(mats[0], mats[1], mats[2], length_km, self.f_hz, earth)
        for key in ("r1_ohm_per_km", "x1_ohm_per_km"):
            if data.get(key) is None:
                message = f"give phase matrices or sequence data (r1, x1 at least){used_by}"
                raise self.error(message, table, row_id, key)
        r1, x1 = data["r1_ohm_per_km"], data["x1_ohm_per_km"]
        r0 = r1 if data["r0_ohm_per_km"] is None else data["r0_ohm_per_km"]
        x0 = x1 if data["x0_ohm_per_km"] is None else data["x0_ohm_per_km"]
        c1 = 0.0 if data["c1_nf_per_km"] is None else data["c1_nf_per_km"]
        c0 = c1 if data["c0_nf_per_km"] is None else data["c0_nf_per_km"]
        return sequence_line_matrices(LineSequence(r1, x1, r0, x0, c1, c0, length_km, n, self.f_hz, earth))

    def _wire(self, row: Mapping[str, Any]) -> WireData:
        given = {k: row[k] for k in ("gmr_m", "radius_m", "rdc_ohm_per_km", "rac_ohm_per_km", "capradius_m")}
        try:
            return WireData.completed(**given)
        except ValueError as exc:
            raise self.error(str(exc), "wires", row["id"], "gmr_m" if "GMR" in str(exc) else "rdc_ohm_per_km") from None

    def _geometry(self, line: Mapping[str, Any], n: int) -> LineGeometry:
        row_id = line["id"]
        g = self.geometries.get(line["geometry"])
        if g is None:
            raise self.error(f"geometry {line['geometry']!r} is not in line_geometries", "lines", row_id, "geometry")
        missing = [w for w in g["wires"] if w not in self.wires]
        if missing:
            raise self.error(f"wire {missing[0]!r} is not in wires", "line_geometries", g["id"], "wires")
        places = list(zip(g["x_m"], g["h_m"], strict=False))
        same = next(((i, j) for j in range(len(places)) for i in range(j) if places[i] == places[j]), None)
        if same is not None:
            i, j = same
            message = (
                f"conductors {i + 1} and {j + 1} are at the same place (x {places[i][0]:g} m, h {places[i][1]:g} m)"
            )
            raise self.error(message, "line_geometries", g["id"], "x_m")
        n_phases = len(g["wires"]) if g["n_phases"] is None else int(g["n_phases"])
        try:
            model = LineGeometry(
                tuple(self.wires[w] for w in g["wires"]), tuple(g["x_m"]), tuple(g["h_m"]), n_phases,
                line["length_km"], line["rho_ohm_m"], EarthModel(line["earth_model"]), g["kron_neutrals"] == "yes",
            )  # fmt: skip
        except ValueError as exc:
            raise self.error(str(exc), "line_geometries", g["id"], "x_m") from None
        if model.n_conductors != n:
            raise self.error(
                f"the geometry has {model.n_conductors} conductors, the line {n}", "lines", row_id, "phases"
            )
        return model

    def _lines(self) -> list[Branch]:
        out = []
        for row in self._rows("lines"):
            row_id = row["id"]
            letters = self._letters(row, "lines", "from", "phases", row["phases"])
            to_letters = self._letters(row, "lines", "to", "to_phases", row["to_phases"] or letters)
            if len(to_letters) != len(letters):
                raise self.error(
                    f"{len(to_letters)} conductors at the to end, {len(letters)} at the from end",
                    "lines",
                    row_id,
                    "to_phases",
                )
            self._refuse_mixed((*letters, *to_letters), "lines", row_id, "to_phases", "a line's ends hold")
            ends = (
                Terminal(row["from"], tuple(CONDUCTOR_OF[x] for x in letters)),
                Terminal(row["to"], tuple(CONDUCTOR_OF[x] for x in to_letters)),
            )
            raw = self._raw_row("lines", row_id)
            if row["switch"]:
                out.append(Branch(f"Line.{row_id}", self._switch(raw, row_id, len(letters)), ends, 0.0))
                continue
            if row["length_km"] is None:
                raise self.error("required key missing (length; only a switch has none)", "lines", row_id, "length_km")
            data: Mapping[str, Any] = row
            data_table, data_id = "lines", row_id
            if row["linecode"] is not None and row["geometry"] is not None:
                raise self.error("give a linecode or a geometry, not both", "lines", row_id, "geometry")
            if row["linecode"] is not None or row["geometry"] is not None:
                earth = _EARTH_KEYS if row["linecode"] is not None else _EARTH_KEYS[:2]
                own = [k for k in (*_MATRIX_KEYS, *_SEQUENCE_KEYS, *earth) if raw.get(k) is not None]
                if own:
                    raise self.error("give a linecode or the line's own data, not both", "lines", row_id, own[0])
            if row["geometry"] is None and raw.get("earth_model") is not None:
                raise self.error("earth_model is a line by geometry's", "lines", row_id, "earth_model")
            if row["linecode"] is not None:
                if row["linecode"] not in self.linecodes:
                    raise self.error(f"linecode {row['linecode']!r} is not in linecodes", "lines", row_id, "linecode")
                data = self.linecodes[row["linecode"]]
                data_table, data_id = "linecodes", row["linecode"]
            model: LineMatrices | LineGeometry
            if row["geometry"] is not None:
                model = self._geometry(row, len(letters))
            else:
                model = self._line_model(data, len(letters), row["length_km"], data_table, data_id, row_id)
            self._check_series_impedance(model, row)
            out.append(Branch(f"Line.{row_id}", model, ends, row["length_km"]))
        return out

    def _switch(self, raw: Mapping[str, Any], row_id: str, n: int) -> LineMatrices:
        """OpenDSS's switch=yes: its own stub impedance and no length, so a key giving either is
        refused (it would be silently unused)."""
        data_keys = ("length_km", "linecode", "geometry", "earth_model", *_MATRIX_KEYS, *_SEQUENCE_KEYS, *_EARTH_KEYS)
        given = next((k for k in data_keys if raw.get(k) is not None), None)
        if given is not None:
            message = f"a switch has OpenDSS's switch impedance and no length: {given} is not a switch's key"
            raise self.error(message, "lines", row_id, given)
        return switch_line_matrices(n, self.f_hz)

    def _check_series_impedance(self, model: LineMatrices | LineGeometry, row: Mapping[str, Any]) -> None:
        """A line's series impedance matrix must be invertible at f*: a zero length or zero r and
        x leave none (OpenDSS puts a tiny conductance in and reports its error 183)."""
        try:
            if isinstance(model, LineGeometry):
                geometry_line_yprim(model, self.f_hz)
            else:
                line_yprim(model, self.f_hz)
        except np.linalg.LinAlgError:
            given = ("linecode", "geometry", *_MATRIX_KEYS, *_SEQUENCE_KEYS)
            key = "length_km" if model.length_km == 0.0 else next(k for k in given if row.get(k) is not None)
            message = f"its series impedance is singular at {self.f_hz:g} Hz (a zero length, or zero r and x)"
            raise self.error(message, "lines", row["id"], key) from None

    def _winding(self, row: Mapping[str, Any], k: int, n: int) -> tuple[Winding, Terminal]:
        w = row[f"w{k}"]
        key = f"w{k}.phases"
        wrapped = {"id": row["id"], "bus": w["bus"]}
        bus_phases = self._bus(w["bus"], "transformers", row["id"], f"w{k}.bus")
        default = bus_phases if w["conn"] == "wye" else _without_n(bus_phases)
        letters = self._letters(wrapped, "transformers", "bus", key, w["phases"] or default, earth=True)
        if len(letters) not in (n, n + 1):
            raise self.error(
                f"{_text(letters)!r}: a winding of {n} phase(s) has {n} phase letters (and one for its neutral or "
                "other end)",
                "transformers",
                row["id"],
                key,
            )
        if w["conn"] == "delta" and n == 3 and (len(set(letters[:3])) != 3 or set(letters[:3]) - set("abc")):
            raise self.error(
                f"a delta winding needs three distinct phases of its bus, got {_text(letters[:3])!r}",
                "transformers",
                row["id"],
                key,
            )
        conductors = tuple(CONDUCTOR_OF.get(x, EARTH) for x in letters) + ((EARTH,) if len(letters) == n else ())
        return _winding_model(w), Terminal(w["bus"], conductors)

    def _transformers(self) -> list[Branch]:
        out = []
        for checked in self._rows("transformers"):
            row, code = self._with_xfmrcode(checked)
            n = row["n_phases"]
            if n not in (1.0, 2.0, 3.0):
                raise self.error(f"{n:g} phases: 1, 2 or 3", "transformers", row["id"], "n_phases")
            ends = self._coded_windings(row, code, int(n))
            t = _transformer_model(row, tuple(w for w, _ in ends), row["lead_lag"] == "lead", self.f_hz)
            out.append(Branch(f"Transformer.{row['id']}", t, tuple(t for _, t in ends), xfmrcode=code))
        return out

    def _with_xfmrcode(self, row: Mapping[str, Any]) -> tuple[Mapping[str, Any], XfmrCode | None]:
        """The transformers row with its xfmrcode's values wherever the row gives none (OpenDSS's
        XfmrCode= fills the transformer, then its own properties override), and the code."""
        name = row["xfmrcode"]
        if name is None:
            self._check_kv(row)
            return row, None
        code = self.xfmrcodes.get(name)
        if code is None:
            raise self.error(f"xfmrcode {name!r} is not in xfmrcodes", "transformers", row["id"], "xfmrcode")
        ks = [k for k in (1, 2, 3) if code[f"w{k}"] is not None]
        given = [k for k in (1, 2, 3) if row[f"w{k}"] is not None]
        if given != ks:
            odd = min(set(ks) ^ set(given))
            message = (
                f"xfmrcode {name!r} has {len(ks)} windings, the row gives {len(given)}: one bus for each of the "
                f"code's windings (w{odd} {'missing' if odd in ks else 'is not one of them'})"
            )
            raise self.error(message, "transformers", row["id"], f"w{odd}")
        raw = self._raw_row("transformers", row["id"])
        merged = dict(row)
        merged |= {key: code[key] for key in _CODE_KEYS if raw.get(key) is None}
        for k in ks:
            own = raw.get(f"w{k}") or {}
            fill = {key: code[f"w{k}"][key] for key in _WINDING_KEYS if own.get(key) is None}
            merged[f"w{k}"] = {**row[f"w{k}"], **fill}
        if name not in self.coded:
            self.coded[name] = XfmrCode(name, self._code_model(code))
        return merged, self.coded[name]

    def _check_kv(self, row: Mapping[str, Any]) -> None:
        """A row without a code gives each winding's kv (the reading's words for a key missing)."""
        for k in (1, 2, 3):
            w = row[f"w{k}"]
            if w is not None and w["kv"] is None:
                key = schema.XFMRCODES.child("w1").child("kv")
                raise self.error(f"required key missing ({key.doc})", "transformers", row["id"], f"w{k}.kv")

    def _code_model(self, code: Mapping[str, Any]) -> Transformer:
        """An xfmrcodes row's data as a transformer of its own (no buses; lag, as OpenDSS's XfmrCode)."""
        n = code["n_phases"]
        if n not in (1.0, 2.0, 3.0):
            raise self.error(f"{n:g} phases: 1, 2 or 3", "xfmrcodes", code["id"], "n_phases")
        windings = tuple(_winding_model(code[f"w{k}"]) for k in (1, 2, 3) if code[f"w{k}"] is not None)
        return _transformer_model(code, windings, False, self.f_hz)

    def _coded_windings(self, row: Mapping[str, Any], code: XfmrCode | None, n: int) -> list[tuple[Winding, Terminal]]:
        """Each winding's model and terminal; a misfit between a code's windings and the row's
        buses names the code too."""
        try:
            return [self._winding(row, k, n) for k in (1, 2, 3) if row[f"w{k}"] is not None]
        except CaseError as error:
            if code is None:
                raise
            own = self._raw_row("transformers", row["id"]).get("n_phases") is not None
            note = f" (xfmrcode {code.name!r})" if own else f" (n_phases {n} from xfmrcode {code.name!r})"
            raise CaseError(error.message + note, error.file, error.table, error.row, error.key) from None

    def _wye_or_delta(self, row: Mapping[str, Any], table: str) -> tuple[Phases, str, str]:
        """(phases, neutral letter or "" for the earth, conn) of a wye or delta element."""
        bus_phases = self._bus(row["bus"], table, row["id"], "bus")
        conn = row["conn"]
        default = bus_phases if conn == "wye" else _without_n(bus_phases)
        letters = self._letters(row, table, "bus", "phases", row["phases"] or default)
        if conn == "wye":
            phases, neutral = (letters[:-1], "n") if letters[-1] == "n" and len(letters) > 1 else (letters, "")
            if "n" in phases or len(set(phases)) != len(phases):
                message = f"{_text(letters)!r}: distinct phases, then n for the neutral"
                raise self.error(message, table, row["id"], "phases")
            return phases, neutral, conn
        if len(letters) not in (2, 3) or "n" in letters or len(set(letters)) != len(letters):
            raise self.error(
                f"{_text(letters)!r}: a delta element spans two or three distinct phases", table, row["id"], "phases"
            )
        return letters, "", conn

    def _refuse_both_legs(self, phases: Phases, conn: str, table: str, row_id: str) -> None:
        """A multi-phase wye bank or source takes OpenDSS's three-phase law (a unit's voltage the
        line-to-line / sqrt 3), wrong for a split-phase service's antiphase legs."""
        if conn == "wye" and _on_both_legs(phases):
            message = "a wye bank or source on both legs s1 s2: give one per leg, or the pair s1s2 (conn delta)"
            raise self.error(message, table, row_id, "phases")

    def _shunt(self, row: Mapping[str, Any], table: str) -> tuple[int, ShuntConnection, tuple[Terminal, ...]]:
        phases, neutral, conn = self._wye_or_delta(row, table)
        self._refuse_both_legs(phases, conn, table, row["id"])
        on = tuple(CONDUCTOR_OF[x] for x in phases)
        if conn == "delta":
            return (1 if len(phases) == 2 else 3), ShuntConnection.DELTA, (Terminal(row["bus"], on),)
        other_bus = row.get("to")
        if other_bus is not None:
            self._letters({"id": row["id"], "bus": other_bus}, table, "bus", "to", phases)
            return len(on), ShuntConnection.WYE, (Terminal(row["bus"], on), Terminal(other_bus, on))
        star = CONDUCTOR_OF[neutral] if neutral else EARTH
        return len(on), ShuntConnection.WYE, (Terminal(row["bus"], on), Terminal(row["bus"], (star,) * len(on)))

    def _capacitors(self) -> list[Branch]:
        out = []
        for row in self._rows("capacitors"):
            n, conn, ends = self._shunt(row, "capacitors")
            if conn is ShuntConnection.DELTA and row["r_ohm"] + row["xl_ohm"] > 0.0:
                raise self.error("a delta bank has no series reactor", "capacitors", row["id"], "r_ohm")
            kv = self._kv(row, "capacitors")
            c = Capacitor(row["kvar"], kv, n, conn, None, row["r_ohm"], row["xl_ohm"], self.f_hz)
            out.append(Branch(f"Capacitor.{row['id']}", c, ends))
        return out

    def _reactors(self) -> list[Branch]:
        out = []
        for row in self._rows("reactors"):
            n, conn, ends = self._shunt(row, "reactors")
            kv = self._kv(row, "reactors")
            r = Reactor(row["kvar"], kv, n, conn, row["r_ohm"], row["x_ohm"], row["rp_ohm"], self.f_hz)
            out.append(Branch(f"Reactor.{row['id']}", r, ends))
        return out

    def _grounds(self) -> list[Branch]:
        """Each ``buses[].ground``: R + jX from the bus's neutral to earth, the reactance
        following the frequency (a one-phase reactor between n and the earth)."""
        out = []
        for row in self._rows("buses"):
            ground = row.get("ground")
            if ground is None:
                continue
            if "n" not in self.buses[row["id"]]:
                raise self.error("a ground is the neutral's: the bus's phases need n", "buses", row["id"], "ground")
            if ground["r_ohm"] == 0.0 and ground["x_ohm"] == 0.0:
                raise self.error(
                    "a ground of zero impedance: a solidly earthed neutral is no explicit n (leave n out of "
                    "the bus's phases) or r_ohm/x_ohm above zero",
                    "buses",
                    row["id"],
                    "ground",
                )
            model = Reactor(0.0, 1.0, 1, ShuntConnection.WYE, ground["r_ohm"], ground["x_ohm"], None, self.f_hz)
            ends = (Terminal(row["id"], (CONDUCTOR_OF["n"],)), Terminal(row["id"], (EARTH,)))
            out.append(Branch(f"Ground.{row['id']}", model, ends, defined=f"{self.source}: buses[{row['id']}].ground"))
        return out

    def _slack(self, row: Mapping[str, Any]) -> Branch:
        bus_phases = self._bus(row["bus"], "sources", row["id"], "bus")
        letters = self._letters(row, "sources", "bus", "phases", row["phases"] or _without_n(bus_phases))
        self._refuse_both_legs(letters, "wye", "sources", row["id"])

        def pair(r_key: str, x_key: str, default: complex | None) -> complex | None:
            if row[r_key] is None and row[x_key] is None:
                return default
            fallback = default if default is not None else 0j
            r = fallback.real if row[r_key] is None else row[r_key]
            x = fallback.imag if row[x_key] is None else row[x_key]
            return complex(r, x)

        z1 = pair("r1_ohm", "x1_ohm", None)
        v = Vsource(
            basekv=self._kv(row, "sources"), pu=row["v_pu"] or 1.0, angle_deg=row["angle_deg"] or 0.0,
            n_phases=len(letters), mvasc3=row["mvasc3_mva"] or 2000.0, mvasc1=row["mvasc1_mva"] or 2100.0,
            x1r1=row["x1_r1"] or 4.0, x0r0=row["x0_r0"] or 3.0, isc3_a=row["isc3_a"], isc1_a=row["isc1_a"],
            z1_ohm=z1, z0_ohm=pair("r0_ohm", "x0_ohm", z1) if z1 is not None else None,
            z2_ohm=pair("r2_ohm", "x2_ohm", None) if z1 is not None else None, base_frequency_hz=self.f_hz,
        )  # fmt: skip
        on = tuple(CONDUCTOR_OF[x] for x in letters)
        return Branch(f"Vsource.{row['id']}", v, (Terminal(row["bus"], on), Terminal(row["bus"], (EARTH,) * len(on))))

    # --- injections -------------------------------------------------------------------------

    def _units(self, row: Mapping[str, Any], table: str) -> tuple[str, list[tuple[str, Node, Node]]]:
        """(conn, each unit's (name, from node, to node)): wye, phase to neutral (or earth);
        delta, the ring's pairs (two letters: one), or those its per-phase powers name."""
        phases, neutral, conn = self._wye_or_delta(row, table)
        bus = row["bus"]
        units = list(phases) if conn == "wye" else [_text(pair) for pair in _delta_ring(phases)]
        named = self._named_units(row, table, units)
        if conn == "wye":
            star: Node = (bus, CONDUCTOR_OF[neutral] if neutral else EARTH)
            return conn, [(x, (bus, CONDUCTOR_OF[x]), star) for x in phases]
        pairs = [p for p in _delta_ring(phases) if _text(p) in named] if named else _delta_ring(phases)
        return conn, [(_text(p), (bus, CONDUCTOR_OF[p[0]]), (bus, CONDUCTOR_OF[p[1]])) for p in pairs]

    def _named_units(self, row: Mapping[str, Any], table: str, units: Sequence[str]) -> set[str]:
        """The units its per-phase mappings name, each one of ``units`` (all the element can have)."""
        named: set[str] = set()
        for key in ("p_kw", "q_kvar"):
            if not isinstance(row[key], Mapping):
                continue
            unknown = sorted(set(row[key]) - set(units))
            if unknown:
                message = f"{', '.join(unknown)}: not a unit of this element (its units: {', '.join(units)})"
                raise self.error(message, table, row["id"], key)
            named |= set(row[key])
        return named

    def _unit_powers(self, row: Mapping[str, Any], key: str, names: Sequence[str]) -> list[float]:
        """Each unit's power (W or var) from a total or a per-phase mapping (kW or kvar)."""
        value = row[key]
        if value is None:
            return [0.0] * len(names)
        if not isinstance(value, Mapping):
            return [value * 1000.0 / len(names)] * len(names)
        return [value.get(name, 0.0) * 1000.0 for name in names]

    def _injection(
        self, row: Mapping[str, Any], table: str, name: str, kind: LoadKind, parameters: tuple[float, ...], sign: float
    ) -> Injection:
        conn, units = self._units(row, table)
        names = [u[0] for u in units]
        p_w = self._unit_powers(row, "p_kw", names)
        q_var = self._unit_powers(row, "q_kvar", names)
        pieces = tuple(Piece(f, t, sign * p, sign * q) for (_, f, t), p, q in zip(units, p_w, q_var, strict=True))
        v_base = unit_voltage_v(self._kv(row, table), len(units), conn == "wye")
        if conn == "wye" and _on_both_legs(tuple(names)):
            v_base = self._kv(row, table) * 1000.0 / 2.0  # each leg half the voltage across both
        return Injection(name, kind, v_base, parameters, pieces)

    def _loads(self) -> list[Injection]:
        out = []
        law_keys = {key.name for key in schema.UNBALANCED_LAW_KEYS}
        for row in self._rows("loads"):
            kind = LOAD_MODELS[row["model"]]
            raw = self._raw_row("loads", row["id"])
            foreign = sorted(k for k in law_keys - set(kind.parameters) if raw.get(k) is not None)
            if foreign:
                raise self.error(f"model {kind.name} does not take {foreign[0]}", "loads", row["id"], foreign[0])
            self._check_law(row, raw, kind)
            parameters = tuple(float(row[p]) for p in kind.parameters)
            out.append(self._injection(row, "loads", f"Load.{row['id']}", kind, parameters, 1.0))
        return out

    def _check_law(self, row: Mapping[str, Any], raw: Mapping[str, Any], kind: LoadKind) -> None:
        """The kind's own rules on the row, its model as written (a ZIP load's shares summing to
        1, the seven values of OpenDSS's ZIPV: none of them has a default)."""
        for error in kind.validate({**row, "model": raw.get("model")}, self.source):
            raise error

    def _pq(self, row: Mapping[str, Any]) -> Injection:
        if row["model"] == "opendss_generator":
            from mgflow.unbalanced.dss_loads import GENERATOR_PQ

            band = (row["vminpu"] or 0.90, row["vmaxpu"] or 1.10)
            return self._injection(row, "sources", f"Generator.{row['id']}", GENERATOR_PQ, band, -1.0)
        for key in ("vminpu", "vmaxpu"):
            if row[key] is not None:
                raise self.error(f"{key} is the opendss_generator model's", "sources", row["id"], key)
        constant = LOAD_MODELS["power"]
        return self._injection(row, "sources", f"Generator.{row['id']}", constant, (0.0, 0.0, 0.0, 0.0), -1.0)

    def _regulators(self, transformers: Mapping[str, Transformer]) -> list[Regulator]:
        out = []
        for row in self._rows("regulators"):
            t = transformers.get(row["transformer"].lower())
            if t is None:
                raise self.error(
                    f"transformer {row['transformer']!r} is not in transformers", "regulators", row["id"], "transformer"
                )
            winding = int(row["winding"]) - 1
            tap_winding = winding if row["tap_winding"] is None else int(row["tap_winding"]) - 1
            for key, k in (("winding", winding), ("tap_winding", tap_winding)):
                if not 0 <= k < len(t.windings):
                    raise self.error(f"the transformer has {len(t.windings)} windings", "regulators", row["id"], key)
            if row["min_tap_pu"] > row["max_tap_pu"]:
                message = f"min_tap_pu {row['min_tap_pu']:g} is above max_tap_pu {row['max_tap_pu']:g}"
                raise self.error(message, "regulators", row["id"], "min_tap_pu")
            pt = row["pt_phase"]
            regulator = Regulator(
                row["id"], row["transformer"].lower(), winding, tap_winding, row["vreg_v"], row["band_v"],
                row["pt_ratio"], row["ct_primary_a"], complex(row["ldc_r_ohm"], row["ldc_x_ohm"]),
                row["delay_s"], int(row["max_tap_change"]), pt if pt in ("max", "min") else int(pt) - 1,
                row["tap_step_pu"], row["min_tap_pu"], row["max_tap_pu"],
            )  # fmt: skip
            out.append(regulator)
        return out

    def _check_kind_keys(self, row: Mapping[str, Any]) -> None:
        """A source row gives only its kind's keys (a slack's p_kw would be silently unused)."""
        raw = self._raw_row("sources", row["id"])
        other = "slack" if row["kind"] == "pq" else "pq"
        foreign = next((k for k in sorted(_KIND_KEYS[other]) if raw.get(k) is not None), None)
        if foreign is not None:
            raise self.error(
                f"{foreign} is a {other} source's key, not a {row['kind']}'s", "sources", row["id"], foreign
            )

    def _grid_forming(self) -> list[GridFormingUnit]:
        """The dgs rows as grid-forming units on three phase conductors of their buses, each
        with its inner loops' negative-sequence admittance."""
        rows = self._rows("dgs")
        controllers = {dg: k for k, c in enumerate(self._voltage_controllers()) for dg in c["dgs"]}
        units = []
        for row, y2 in zip(rows, self._negative_sequence_admittances(rows), strict=True):
            letters = self._letters(row, "dgs", "bus", "phases", row["phases"])
            if len(letters) != 3 or "n" in letters:
                raise self.error(f"{_text(letters)}: a unit takes three phase conductors (a three-leg bridge)",
                                 "dgs", row["id"], "phases")  # fmt: skip
            kind = UNIT_KINDS[row["control"]]
            at_bus = Terminal(row["bus"], tuple(CONDUCTOR_OF[x] for x in letters))
            held = at_bus
            if row["feeder"] is not None:
                held = Terminal(f"{row['id']}.c", (1, 2, 3))
                self.feeders.append(self._feeder(row, held, at_bus))
            units.append(
                GridFormingUnit(
                    f"DG.{row['id']}",
                    held,
                    kind,
                    self._kv(row, "dgs") * 1e3,
                    row["kp"],
                    row["kq"],
                    row["p_set_kw"] * 1e3,
                    row["q_set_kvar"] * 1e3,
                    row["v_set_pu"],
                    controllers.get(row["id"], -1),
                    y2_s=complex(y2),
                    defined=f"dgs[{row['id']}]",
                    kept={k: row[k] for k in _UNIT_KEPT if row.get(k) is not None},
                )
            )
        return units

    def _feeder(self, row: Mapping[str, Any], node: Terminal, bus: Terminal) -> Branch:
        """A unit's feeder from its filter-capacitor node ``<id>.c`` to its bus: a series R + jX
        on each phase, no coupling nor earth return, its reactance following the frequency."""
        feeder = row["feeder"]
        for key in ("r_pu", "x_pu"):
            if feeder.get(key) is not None:
                raise self.error("an unbalanced case's feeder takes r_ohm and x_ohm or l_mh", "dgs", row["id"],
                                 f"feeder.{key}")  # fmt: skip
        x_ohm = (
            feeder["x_ohm"] if feeder.get("x_ohm") is not None else 2e-3 * math.pi * self.f_hz * (feeder["l_mh"] or 0.0)
        )
        eye = np.eye(3)
        model = LineMatrices(eye * (feeder["r_ohm"] or 0.0), eye * x_ohm, np.zeros((3, 3)), 1.0, self.f_hz,
                             EarthReturn(0.0, 0.0))  # fmt: skip
        return Branch(f"Line.{row['id']}_feeder", model, (node, bus), None, f"dgs[{row['id']}].feeder")

    def _negative_sequence_admittances(self, rows: Sequence[Mapping[str, Any]]) -> np.ndarray:
        """Each unit's y2 (S) at -f*: its inner loops' closed-loop admittance there
        (``mgflow.kinds.sequence_impedance``), on an impedance base of its own (v_kv^2 / 1 MVA)."""
        if not rows:
            return np.zeros(0, dtype=complex)
        z_base_ohm = np.array([self._kv(row, "dgs") ** 2 for row in rows])
        loops = unit_dynamics(rows, z_base_ohm, 2.0 * math.pi * self.f_hz, self.source,
                              "the unbalanced power flow (the unit's negative-sequence impedance)")  # fmt: skip
        y_pu = unit_admittance_pu(loops, np.array([-self.f_hz]), self.f_hz)[0]
        return np.asarray(np.conj(y_pu) / z_base_ohm, dtype=complex)

    def _voltage_controllers(self) -> list[dict[str, Any]]:
        secondary = self.checked.get("secondary") or {}
        return list(secondary.get("voltage") or [])

    def _secondary(self, units: Sequence[GridFormingUnit]) -> SecondaryControl | None:
        secondary = self.checked.get("secondary")
        if secondary is None:
            if any(u.kind.restored for u in units):
                name = next(u.name for u in units if u.kind.restored).partition(".")[2]
                raise self.error("a hierarchical unit needs the case's secondary section", "dgs", name, "control")
            return None

        def three(bus: str, where: str, row: str) -> tuple[str, tuple[int, int, int]]:
            phases = _without_n(self._bus(bus, where, row, "bus"))
            if tuple(phases) != _THREE_PHASE:
                raise self.error(f"the restored bus {bus!r} needs phases a, b and c (its sequence voltages)",
                                 where, row, "bus")  # fmt: skip
            return bus, (1, 2, 3)

        frequency = secondary["frequency"]
        controllers = self._voltage_controllers()
        return SecondaryControl(
            three(frequency["bus"], "secondary.frequency", frequency["bus"]),
            frequency["ki"],
            math.radians(frequency["angle0_deg"]),
            tuple(three(c["bus"], "secondary.voltage", c["bus"]) for c in controllers),
            tuple(c["v_ref_pu"] for c in controllers),
            self.raw["secondary"],
        )

    def circuit(self) -> PhaseCircuit:
        sources = self._rows("sources")
        self.feeders: list[Branch] = []
        units = self._grid_forming()
        network = self.network
        sourced = network is not None and any(isinstance(b.model, Vsource) for b in network.branches)
        if not units and not sourced and not any(row["kind"] == "slack" for row in sources):
            raise self.error("an unbalanced case needs a slack source or grid-forming units (dgs)", "sources", None,
                             "kind")  # fmt: skip
        for row in sources:
            self._check_kind_keys(row)
        slacks = [self._slack(row) for row in sources if row["kind"] == "slack"]
        transformers = self._transformers()
        branches = (
            *slacks,
            *self._lines(),
            *transformers,
            *self._capacitors(),
            *self._reactors(),
            *self._grounds(),
            *self.feeders,
        )
        injections = (*self._loads(), *(self._pq(row) for row in sources if row["kind"] == "pq"))
        by_name = {b.name.partition(".")[2].lower(): b.model for b in transformers}
        regulators = self._regulators({k: m for k, m in by_name.items() if isinstance(m, Transformer)})
        bases = tuple(self.checked["base"]["v_bases_kv"] or ())
        own = PhaseCircuit(
            self.checked["name"], self.source, self.f_hz, bases, branches, injections, tuple(regulators),
            units=tuple(units), secondary=self._secondary(units),
        )  # fmt: skip
        return own if network is None else self._on_network(own, network)

    def _on_network(self, own: PhaseCircuit, network: PhaseCircuit) -> PhaseCircuit:
        """The case's elements added to its network script's; a name both hold is refused."""
        theirs = {name.lower() for name in (*(b.name for b in network.branches), *(i.name for i in network.injections))}
        ours = [(b.name, b.defined) for b in own.branches] + [(i.name, i.defined) for i in own.injections]
        clash = next(((name, defined) for name, defined in ours if name.lower() in theirs), None)
        if clash is not None:
            raise self.error(f"{clash[0]} is also an element of the network script (disable it there, or rename)",
                             clash[1].partition("[")[0] or "network")  # fmt: skip
        bases = tuple(dict.fromkeys((*network.voltage_bases_kv, *own.voltage_bases_kv)))
        return replace(
            own,
            voltage_bases_kv=bases,
            branches=(*network.branches, *own.branches),
            injections=(*network.injections, *own.injections),
            regulators=(*network.regulators, *own.regulators),
            notes=network.notes,
        )
