"""``mgflow scan``: driving-point impedances Z_kk(f) of a case's buses, their resonances
and the switching harmonics that land near them (thesis ch. 1.2)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mgflow import defaults
from mgflow.bounds import SCAN_ENTRIES
from mgflow.case.model import Case
from mgflow.converters import carrier_ratio
from mgflow.errors import CaseError
from mgflow.network import ComplexArray, FloatArray, IntArray
from mgflow.results import FileContent, KeyedTable, ResultMethods, columns_csv, rows_csv, to_json
from mgflow.scan.harmonics import HarmonicPrediction, predict_harmonics
from mgflow.scan.network import DENSE_MAX, POWER_LOAD_LAWS, ScanNetwork, driving_points, scan_network, solved
from mgflow.scan.resonance import Resonance, log_grid, near, resonances, switching_bands

UNITS = ("passive", "closed-loop")
POLE_WIDTH = 1e-4  # relative: a resonance this near a droop island's pole at f1 is that pole
CHUNK_ENTRIES = 4_000_000  # matrix entries formed at once (64 MB complex), whatever --points


@dataclass(frozen=True)
class BandWarning:
    bus: str
    unit: str
    f_hz: float
    order: float  # the resonance's, f / f*
    band_order: int


@dataclass(frozen=True)
class ScanResult(ResultMethods):
    case_name: str
    buses: tuple[str, ...]
    f_hz: FloatArray
    z_ohm: ComplexArray  # (frequencies, buses), in z_unit
    resonances: tuple[Resonance, ...]
    warnings: tuple[BandWarning, ...]
    f_nominal_hz: float
    band_tolerance: float
    bands: dict[str, list[tuple[int, int]]] = field(default_factory=dict)  # per unit with a converter
    harmonics: HarmonicPrediction | None = None
    transfer: tuple[tuple[str, str], ...] = ()  # (into, seen at) pairs asked for
    z_transfer_ohm: ComplexArray | None = None  # (frequencies, pairs)
    units: str = "passive"
    power_loads: str = "impedance"
    z_negative_ohm: ComplexArray | None = None  # the negative-sequence Z_kk(f) where it differs
    notes: tuple[str, ...] = ()
    z_unit: str = "ohm"  # p.u. (of the case's base) where it has no voltage base
    timings_s: Mapping[str, float] = field(default_factory=dict)  # network, grid, resonances, rest

    @property
    def status(self) -> str:
        return "resonance_near_switching" if self.warnings else "clear"

    @property
    def shorted(self) -> list[str]:
        """The buses asked for that an ideal source holds (Z = 0 at every frequency)."""
        return [bus for k, bus in enumerate(self.buses) if not np.any(self.z_ohm[:, k])]

    def _resonance_row(self, r: Resonance) -> dict[str, Any]:
        return {
            "bus": r.bus,
            "kind": r.kind,
            "f_hz": r.f_hz,
            "order": r.f_hz / self.f_nominal_hz,
            f"z_{self.z_unit}": r.z_ohm,
            "quality": r.quality,
        }

    def tables(self) -> dict[str, KeyedTable]:
        rows = [{"id": f"{r.bus}@{r.f_hz:.6g}", **self._resonance_row(r)} for r in self.resonances]
        names = ["id", "bus", "kind", "f_hz", "order", f"z_{self.z_unit}", "quality"]
        return {"resonances": KeyedTable.from_rows(rows, names=names)}

    def impedance_columns(self) -> dict[str, FloatArray]:
        columns = {"f_hz": self.f_hz}
        named = [(bus, self.z_ohm[:, k]) for k, bus in enumerate(self.buses)]
        if self.z_transfer_ohm is not None:
            named += [(f"{a}~{b}", self.z_transfer_ohm[:, k]) for k, (a, b) in enumerate(self.transfer)]
        for name, z in named:
            columns[f"{name}.z_{self.z_unit}"] = np.abs(z)
            columns[f"{name}.phase_deg"] = np.degrees(np.angle(z))
        if self.z_negative_ohm is not None:
            for k, bus in enumerate(self.buses):
                columns[f"{bus}.zn_{self.z_unit}"] = np.abs(self.z_negative_ohm[:, k])
                columns[f"{bus}.zn_phase_deg"] = np.degrees(np.angle(self.z_negative_ohm[:, k]))
        return columns

    def harmonic_rows(self) -> list[dict[str, Any]]:
        """harmonics.csv: each bus's predicted sideband amplitudes, p.u. and % of its fundamental."""
        h = self.harmonics
        if h is None:
            return []
        return [
            {
                "bus": bus,
                "order": int(order),
                "amplitude_pu": float(h.amplitude_pu[j, k]),
                "pct": float(100.0 * h.amplitude_pu[j, k] / h.fundamental_pu[k]),
            }
            for k, bus in enumerate(h.buses)
            for j, order in enumerate(h.orders)
        ]

    def to_dict(self) -> dict[str, Any]:
        harmonics = None
        if self.harmonics is not None:
            harmonics = {bus: float(thd) for bus, thd in zip(self.harmonics.buses, self.harmonics.thd_pct, strict=True)}
        return {
            "harmonics_thd_pct": harmonics,
            "case": self.case_name,
            "status": self.status,
            "units": self.units,
            "z_unit": self.z_unit,
            "power_loads": self.power_loads,
            "notes": list(self.notes),
            "buses": list(self.buses),
            "shorted": self.shorted,
            "f_min_hz": float(self.f_hz[0]),
            "f_max_hz": float(self.f_hz[-1]),
            "points": len(self.f_hz),
            "resonances": [self._resonance_row(r) for r in self.resonances],
            "warnings": [w.__dict__ for w in self.warnings],
            "bands": {unit: [h for _, h in bands] for unit, bands in self.bands.items()},
            "timings_s": dict(self.timings_s),
        }

    def files(self) -> Mapping[str, FileContent]:
        """scan.json; harmonics.csv where predicted; impedance.csv; resonances.csv."""
        files: dict[str, FileContent] = {"scan.json": to_json(self.to_dict())}
        if self.harmonics is not None:
            files["harmonics.csv"] = rows_csv(self.harmonic_rows(), ["bus", "order", "amplitude_pu", "pct"], "\n")
        files["impedance.csv"] = columns_csv(self.impedance_columns())
        names = ["bus", "kind", "f_hz", "order", f"z_{self.z_unit}", "quality"]
        rows = [{k: r[k] for k in names} for r in self.tables()["resonances"]]
        files["resonances.csv"] = rows_csv(rows, names, "\n")
        return files


def scan(
    case: Case,
    buses: tuple[str, ...] | None = None,
    f_min_hz: float = defaults.SCAN_F_MIN_HZ,
    f_max_hz: float = defaults.SCAN_F_MAX_HZ,
    points: int = defaults.SCAN_POINTS,
    units: str = defaults.SCAN_UNITS,
    band_tolerance: float = defaults.SCAN_BAND_TOLERANCE,
    harmonics: bool = False,
    transfer: tuple[tuple[str, str], ...] = (),
    power_loads: str | None = None,
    max_entries: int = SCAN_ENTRIES.default,
) -> ScanResult:
    """Z_kk(f) at ``buses`` (default: every node) on a logarithmic grid, its resonances
    refined, a warning for each within ``band_tolerance`` of a converter's switching band,
    the ``transfer`` impedances (the voltage at b for a unit current into a, per pair (a, b))
    and, with ``harmonics``, the predicted switching harmonics. ``power_loads``: the law of
    the power loads (``scan.network.POWER_LOAD_LAWS``; passive units default to impedance,
    the closed-loop model carries the admittance). A grid of more than ``max_entries``
    matrix entries (points x nodes^2) is refused (CaseError), before any is formed."""
    started = time.perf_counter()
    power_loads = _checked_options(units, power_loads, harmonics, f_min_hz, f_max_hz, points)
    sn = scan_network(case, power_loads)
    nodes = sn.net.n_node
    SCAN_ENTRIES.check(
        float(points) * nodes * nodes, f"--points {points} at {nodes} nodes", "fewer --points", max_entries
    )
    chosen = _chosen(sn, buses)
    f_nom = sn.net.omega_nom_rad_s / (2.0 * math.pi)
    f_hz = log_grid(f_min_hz, f_max_hz, points)
    into, seen = chosen, chosen
    if transfer:
        into, seen = (_chosen(sn, tuple(pair[i] for pair in transfer), "--transfer") for i in (0, 1))
    z_of, z_at, pole_hz = _impedance_functions(case, sn, units, np.concatenate([chosen, into, seen]))
    built = time.perf_counter()
    z = z_of(f_hz, chosen, chosen)
    gridded = time.perf_counter()
    names = [sn.net.node_ids[i] for i in chosen]
    found = resonances(names, f_hz, z, lambda f, column: z_at(f, chosen[column]))
    refined = time.perf_counter()
    found, notes = _pole_left_out(found, pole_hz)
    if sn.per_unit:
        notes.insert(0, "the case has no voltage base (base.v_kv): impedances in p.u. of its base")
    bands = _bands(case, f_nom)
    predicted = predict_harmonics(case, sn, chosen) if harmonics else None
    z_transfer = z_of(f_hz, into, seen) if transfer else None
    # A negative-sequence space vector turns at -f: its ratio is Z(-f), and the sequence
    # phasors' convention (phase a's phasor, the same as the passive scan's) is its conjugate.
    # Passive elements and impedance loads are the same to both sequences.
    both = units == "closed-loop" or power_loads == "admittance"
    z_negative = np.conj(z_of(-f_hz, chosen, chosen)) if both else None
    return ScanResult(
        case.name,
        tuple(names),
        f_hz,
        z,
        tuple(found),
        tuple(_band_warnings(found, bands, f_nom, band_tolerance)),
        f_nom,
        band_tolerance,
        bands,
        predicted,
        tuple(transfer),
        z_transfer,
        units,
        power_loads,
        z_negative,
        tuple(notes),
        "pu" if sn.per_unit else "ohm",
        {
            "network": built - started,
            "grid": gridded - built,
            "resonances": refined - gridded,
            "rest": time.perf_counter() - refined,
        },
    )


def _impedance_functions(
    case: Case, sn: ScanNetwork, units: str, needed: np.ndarray
) -> tuple[ImpedanceFunction, PairImpedances, float | None]:
    """Z on a grid, Z_kk at points a node each (the refinement's), and the pole of a droop
    island's closed loop (None for passive units or a held frequency)."""
    f_nom = sn.net.omega_nom_rad_s / (2.0 * math.pi)
    if units == "passive":
        return _passive(sn, f_nom), _passive_pairs(sn, f_nom), None
    return _closed_loop(case, sn, needed)


def _checked_options(
    units: str, power_loads: str | None, harmonics: bool, f_min_hz: float, f_max_hz: float, points: int
) -> str:
    """The power loads' law the options come to, or CaseError where they disagree."""
    if units not in UNITS:
        raise CaseError(f"--units must be passive or closed-loop, got {units!r}")
    power_loads = power_loads or ("impedance" if units == "passive" else "admittance")
    if power_loads not in POWER_LOAD_LAWS:
        raise CaseError(f"--power-loads must be impedance or admittance, got {power_loads!r}")
    if units == "closed-loop" and power_loads != "admittance":
        raise CaseError(
            "--units closed-loop carries the power loads as the time-domain model does (--power-loads admittance)"
        )
    if units == "closed-loop" and harmonics:
        raise CaseError(
            "--harmonics predicts with passive units (the bridges' sidebands behind their filters); "
            "run it without --units closed-loop"
        )
    if not 0.0 < f_min_hz < f_max_hz:
        raise CaseError(f"expected 0 < --f-min < --f-max, got {f_min_hz:g} and {f_max_hz:g} Hz")
    if points < 3:
        raise CaseError(f"--points must be at least 3, got {points}")
    return power_loads


def _pole_left_out(found: list[Resonance], pole_hz: float | None) -> tuple[list[Resonance], list[str]]:
    """The resonances without the droop island's pole at f1 (where it has one), and the note
    that says so."""
    if pole_hz is None:
        return found, []
    return [r for r in found if abs(r.f_hz / pole_hz - 1.0) > POLE_WIDTH], [
        f"Z has a pole at the island's frequency {pole_hz:.6f} Hz, left out of the resonances: a droop "
        "island's angle is free, and a current at that frequency turns the whole island"
    ]


def _band_warnings(
    found: list[Resonance], bands: dict[str, list[tuple[int, int]]], f_nom_hz: float, tolerance: float
) -> list[BandWarning]:
    return [
        BandWarning(r.bus, unit, r.f_hz, r.f_hz / f_nom_hz, h)
        for r in found
        for unit, unit_bands in bands.items()
        for h in near(r.f_hz / f_nom_hz, unit_bands, tolerance)
    ]


ImpedanceFunction = Callable[[FloatArray, np.ndarray, np.ndarray], ComplexArray]
# (Z_kk, dZ_kk/df) at f[j] of node nodes[j]
PairImpedances = Callable[[FloatArray, IntArray], tuple[ComplexArray, ComplexArray]]


def _passive(sn: ScanNetwork, f_nom_hz: float) -> ImpedanceFunction:
    """As ``_closed_loop``'s: space vectors, a negative frequency the negative sequence's."""

    def z_of(f_hz: FloatArray, into: np.ndarray, seen: np.ndarray) -> ComplexArray:
        negative = np.asarray(f_hz) < 0.0
        z = impedances(sn, np.abs(f_hz) / f_nom_hz, into, seen, negative)
        return np.asarray(np.where(negative[:, None], np.conj(z), z))

    return _chunked(z_of, lambda columns: _entries(sn, columns))


def _passive_pairs(sn: ScanNetwork, f_nom_hz: float) -> PairImpedances:
    """Z_kk and its exact dZ_kk/df at positive frequencies, a node each (the resonances'
    refinement): one factorization a point, the points in one batched call."""
    chunk = _chunk(_entries(sn, 1))

    def z_at(f_hz: FloatArray, nodes: IntArray) -> tuple[ComplexArray, ComplexArray]:
        f = np.asarray(f_hz, dtype=float)
        parts = [pair_impedances(sn, f[part] / f_nom_hz, nodes[part]) for part in _pieces(len(f), chunk)]
        z, dz_dnu = (np.concatenate([part[i] for part in parts]) for i in (0, 1))
        return z, dz_dnu / f_nom_hz

    return z_at


def _pairs_by_node(z_of: ImpedanceFunction, slope_of: ImpedanceFunction) -> PairImpedances:
    """Z_kk and dZ_kk/df at frequencies a node each, from ``z_of`` and its exact d/df
    ``slope_of`` (the closed loop's), one call each a node."""

    def z_at(f_hz: FloatArray, nodes: IntArray) -> tuple[ComplexArray, ComplexArray]:
        f = np.asarray(f_hz, dtype=float)
        out = np.zeros((2, len(f)), dtype=complex)
        for node in np.unique(nodes):
            at, node_only = nodes == node, np.array([node])
            out[0, at], out[1, at] = (function(f[at], node_only, node_only)[:, 0] for function in (z_of, slope_of))
        return out[0], out[1]

    return z_at


def _chunk(entries_per_frequency: int) -> int:
    """Frequencies a call: at most CHUNK_ENTRIES matrix entries formed at once, so that
    the memory of a scan does not grow with its points (each frequency is solved on its
    own)."""
    return max(1, CHUNK_ENTRIES // max(1, entries_per_frequency))


def _pieces(n: int, chunk: int) -> list[slice]:
    return [slice(first, first + chunk) for first in range(0, max(n, 1), chunk)]


def _chunked(z_of: ImpedanceFunction, entries_per_frequency: Callable[[int], int]) -> ImpedanceFunction:
    """``z_of`` on at most CHUNK_ENTRIES matrix entries a call (``_chunk``), the entries a
    frequency given the columns asked for."""

    def in_chunks(f_hz: FloatArray, into: np.ndarray, seen: np.ndarray) -> ComplexArray:
        f = np.asarray(f_hz, dtype=float)
        chunk = _chunk(entries_per_frequency(len(into)))
        if len(f) <= chunk:
            return z_of(f, into, seen)
        return np.vstack([z_of(f[part], into, seen) for part in _pieces(len(f), chunk)])

    return in_chunks


def _entries(sn: ScanNetwork, columns: int) -> int:
    """Entries formed a frequency: the dense matrix's (up to DENSE_MAX open nodes), else
    the right-hand sides' and solutions' only. The sparse path factors one frequency at a
    time and never forms a dense matrix; sizing its chunks as dense ones (4 frequencies a
    call at 1000 nodes) would forfeit its batched assembly."""
    if len(sn.open_nodes) <= DENSE_MAX:
        return int(sn.net.n_node**2)
    return len(sn.open_nodes) * max(1, columns)


def _closed_loop(
    case: Case, sn: ScanNetwork, needed: np.ndarray
) -> tuple[ImpedanceFunction, PairImpedances, float | None]:
    """(frequencies, pairs) in ohm (p.u. without a voltage base) from the linearised
    averaged model, probes at ``needed`` (a negative frequency is the negative sequence's),
    Z_kk with its exact dZ_kk/df at points a node each (the refinement's), and the
    frequency of its pole in a droop island (None where the frequency is held)."""
    from mgflow.scan.closed_loop import closed_loop

    nodes = np.unique(needed)
    loop = closed_loop(case, tuple(sn.net.node_ids[i] for i in nodes))
    position = {int(node): k for k, node in enumerate(nodes)}

    def in_ohm(law: Callable[[FloatArray, IntArray, IntArray], ComplexArray]) -> ImpedanceFunction:
        def z_of(f_hz: FloatArray, into: np.ndarray, seen: np.ndarray) -> ComplexArray:
            a = np.array([position[int(i)] for i in into], dtype=np.int64)
            b = np.array([position[int(i)] for i in seen], dtype=np.int64)
            scale = np.sqrt(sn.z_reported[into] * sn.z_reported[seen])
            return np.asarray(law(f_hz, a, b) * scale[None, :])

        return _chunked(z_of, lambda columns: len(loop.eigenvalues) * len(needed))

    z_of, slope_of = in_ohm(loop.impedances_pu), in_ohm(loop.slopes_pu)
    pole = None if sn.net.frequency_fixed else loop.at_zero.omega_frame_rad_s / (2.0 * math.pi)
    return z_of, _pairs_by_node(z_of, slope_of), pole


def impedances(
    sn: ScanNetwork,
    nu: FloatArray,
    nodes: np.ndarray,
    seen_at: np.ndarray | None = None,
    negative: np.ndarray | None = None,
) -> ComplexArray:
    """(frequencies, nodes): in ohm (p.u. without a voltage base) at each nu, the voltage at
    ``seen_at[k]`` (default ``nodes[k]``: Z_kk) for a unit current into ``nodes[k]``, as
    positive-sequence phasors (negative-sequence ones where ``negative``); 0 where either
    is shorted."""
    seen = nodes if seen_at is None else seen_at
    into, rows = sn.position[nodes], sn.position[seen]
    columns = np.flatnonzero((into >= 0) & (rows >= 0))
    out = np.zeros((len(nu), len(nodes)), dtype=complex)
    if not len(columns):
        return out
    into, rows = into[columns], rows[columns]
    unit = np.zeros((len(sn.open_nodes), len(into)), dtype=complex)
    unit[into, np.arange(len(into))] = 1.0
    out[:, columns] = solved(sn, nu, unit, negative)[:, rows, np.arange(len(rows))]
    # Z in ohm between two bases: Z_pu V_i V_j / S
    scale = np.sqrt(sn.z_reported[nodes] * sn.z_reported[seen])
    return np.asarray(out * scale[None, :], dtype=complex)


def pair_impedances(sn: ScanNetwork, nu: FloatArray, nodes: IntArray) -> tuple[ComplexArray, ComplexArray]:
    """(points,) each: Z_kk of node ``nodes[j]`` at nu[j] (positive sequence), as
    ``impedances`` gives it, and its exact dZ_kk/dnu (``driving_points``); 0 where the node
    is shorted."""
    at = sn.position[nodes]
    kept = np.flatnonzero(at >= 0)
    z, dz = np.zeros(len(nodes), dtype=complex), np.zeros(len(nodes), dtype=complex)
    if len(kept):
        z[kept], dz[kept] = driving_points(sn, nu[kept], at[kept])
    scale = np.sqrt(sn.z_reported[nodes] * sn.z_reported[nodes])  # as impedances' Z_ij scale
    return np.asarray(z * scale, dtype=complex), np.asarray(dz * scale, dtype=complex)


def _chosen(sn: ScanNetwork, buses: tuple[str, ...] | None, option: str = "--bus") -> np.ndarray:
    ids = list(sn.net.node_ids)
    if buses is None:
        return np.arange(len(ids))
    unknown = [b for b in buses if b not in ids]
    if unknown:
        raise CaseError(f"{option}: no node {', '.join(unknown)} (the nodes are {', '.join(ids)})")
    return np.array([ids.index(b) for b in buses])


def _bands(case: Case, f_nom_hz: float) -> dict[str, list[tuple[int, int]]]:
    """Each unit with a converter: its SPWM bands."""
    bands = {}
    for dg in case.dgs:
        conv = dg.get("converter")
        if conv is not None:
            bands[str(dg["id"])] = switching_bands(carrier_ratio(case, str(dg["id"]), conv, f_nom_hz))
    return bands
