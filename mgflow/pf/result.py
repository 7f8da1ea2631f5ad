"""The solved operating point, in the units users read (kW, kvar, degrees, Hz)."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mgflow import devices, kinds
from mgflow.errors import CaseError
from mgflow.network import ComplexArray, FloatArray, Network, branch_parts
from mgflow.pf.formulation import Formulation, State
from mgflow.results import FileContent, KeyedTable, ResultMethods, table_files

if TYPE_CHECKING:
    import pandas as pd


Columns = dict[str, Any]  # column name -> numpy array or sequence, all of one length

TABLES = ("buses", "dgs", "sources", "loads", "lines", "feeders")
# status: the mismatch met the tolerance, or stopped falling above it at the rounding
# floor of the network (accepted, with a warning that says why)
CONVERGED, ROUNDING_FLOOR = "converged", "rounding_floor"
# Below this |V| a solution is far from any operating point a network is run at: most
# likely the low-voltage solution of the power-flow equations, reached from a poor start.
IMPLAUSIBLE_V_PU = 0.5


@dataclass(frozen=True)
class PowerFlowResult(ResultMethods):
    """Everything ``mgflow solve`` reports; ``to_dict`` is the JSON of ``--json``.

    ``buses``, ``dgs``, ``sources``, ``loads``, ``lines`` and ``feeders`` are tables keyed
    by element id: ``result.buses["B3"]["v_pu"]``, ``for row in result.dgs``,
    ``result.buses.column("v_pu")`` for the array. A failed power flow raises
    ``ConvergenceError`` instead of returning; ``converged`` says whether the mismatch
    met the tolerance (``status`` "converged") or stopped at the rounding floor above it
    ("rounding_floor", with a warning).
    """

    case_name: str
    status: str
    iterations: int
    mismatch_history: list[float]
    tolerance: float
    frequency_hz: float
    solution: Mapping[str, KeyedTable]
    totals: dict[str, float]
    secondary: dict[str, Any] | None
    warnings: list[str]
    timings_s: Mapping[str, float] = field(default_factory=dict)
    state: State | None = field(default=None, repr=False, compare=False)
    islands: list[dict[str, Any]] = field(default_factory=list)  # one entry per island, when several

    @property
    def converged(self) -> bool:
        return self.status == CONVERGED

    def single_state(self) -> State:
        """The Newton state of a one-network result; several islands have one each and
        no study past the power flow takes them."""
        if self.state is None:
            raise CaseError(
                f"{self.case_name}: the network has {len(self.islands)} islands; this study takes one synchronous "
                "network (only mgflow solve solves islands)"
            )
        return self.state

    def tables(self) -> Mapping[str, KeyedTable]:
        return self.solution

    def table(self, name: str) -> KeyedTable:
        return self.solution[name]

    @property
    def columns(self) -> dict[str, Mapping[str, Any]]:
        """Each table's columns (arrays), by table name."""
        return {name: table.columns for name, table in self.solution.items()}

    @property
    def buses(self) -> KeyedTable:
        return self.solution["buses"]

    @property
    def dgs(self) -> KeyedTable:
        return self.solution["dgs"]

    @property
    def sources(self) -> KeyedTable:
        return self.solution["sources"]

    @property
    def loads(self) -> KeyedTable:
        return self.solution["loads"]

    @property
    def lines(self) -> KeyedTable:
        return self.solution["lines"]

    @property
    def feeders(self) -> KeyedTable:
        return self.solution["feeders"]

    @property
    def loss_kw(self) -> float:
        return self.totals["loss_kw"]

    def bus(self, bus_id: str) -> dict[str, Any]:
        """``buses[bus_id]``."""
        row: dict[str, Any] = self.buses[bus_id]
        return row

    def dg(self, dg_id: str) -> dict[str, Any]:
        """``dgs[dg_id]``."""
        row: dict[str, Any] = self.dgs[dg_id]
        return row

    def to_dict(self) -> dict[str, Any]:
        return {
            "case": self.case_name,
            "status": self.status,
            "converged": self.converged,
            "iterations": self.iterations,
            "mismatch_history": self.mismatch_history,
            "tolerance": self.tolerance,
            "frequency_hz": self.frequency_hz,
            **{name: self.solution[name].records() for name in TABLES},
            "totals": self.totals,
            "loss_kw": self.loss_kw,
            "secondary": self.secondary,
            "warnings": self.warnings,
            "timings_s": dict(self.timings_s),
            **({"islands": self.islands} if self.islands else {}),
        }

    def files(self) -> Mapping[str, FileContent]:
        """result.json and a CSV of each kind of element the case has."""
        return table_files(self.to_dict(), TABLES, "result.json")

    def to_frames(self) -> dict[str, pd.DataFrame]:
        """One pandas DataFrame per table, indexed by id, and the convergence history."""
        import pandas as pd

        frames = super().to_frames()
        frames["convergence"] = pd.DataFrame(
            {"iteration": range(len(self.mismatch_history)), "mismatch_pu": self.mismatch_history}
        ).set_index("iteration")
        return frames


def rating_warnings(ids: Any, s_pu: FloatArray, s_max_pu: FloatArray, kw_per_pu: float) -> list[str]:
    """One warning per unit whose apparent power S exceeds its s_max_kva (none without one)."""
    loading = 100.0 * s_pu / s_max_pu
    return [
        f"unit {ids[k]}: S = {s_pu[k] * kw_per_pu:.3f} kVA exceeds s_max_kva {s_max_pu[k] * kw_per_pu:g} "
        f"({loading[k]:.1f} %)"
        for k in np.flatnonzero(s_pu > s_max_pu + 1e-9)
    ]


def _outside(value: FloatArray, low: FloatArray, high: FloatArray) -> NDArray[np.bool_]:
    """Where value leaves [low, high]; a nan limit is no limit (comparisons with nan are False)."""
    return (value < low - 1e-9) | (value > high + 1e-9)


def build_result(
    form: Formulation,
    state: State,
    history: list[float],
    tolerance: float,
    timings: Mapping[str, float],
    floor_pu: float = 0.0,
) -> PowerFlowResult:
    """The report of a converged state in the case's units: bus voltages, each unit's and
    source's P and Q (slack and pv sources share what their node leaves over), load
    draws, branch flows and losses, totals, the secondary-control outputs, and a warning
    for every limit left, for an implausibly low voltage, and for a mismatch that stopped
    at the rounding floor ``floor_pu`` above the tolerance."""
    started = time.perf_counter()
    net = form.net
    kw = net.s_base_va / 1e3  # kW (kvar, kVA) per p.u.
    # At slack and pv nodes the mismatch is what those sources must inject.
    leftover, v, _ = form._complex_mismatch(state)
    buses, bus_warnings = _bus_table(net, state)
    dgs, unit_warnings, p_dg, q_dg = _unit_table(form, state, kw)
    loads, load_p_pu, load_q_pu = _load_table(form, state, kw)
    sources, source_warnings, p_src, q_src = _source_table(net, leftover, kw)
    lines, feeders, branch_warnings, loss_pu = _branch_tables(net, v, state.nu, kw)
    warnings = [
        *_implausible_voltage(net, state.vm_pu),
        *bus_warnings,
        *unit_warnings,
        *source_warnings,
        *branch_warnings,
        *_floor_warning(history[-1], tolerance, floor_pu),
    ]
    totals = {
        "generation_kw": float((p_dg.sum() + p_src.sum()) * kw),
        "load_kw": float(load_p_pu * kw),
        "shunt_kw": float(np.sum(net.g_shunt_pu * state.vm_pu**2) * kw),
        "loss_kw": float(np.sum(loss_pu) * kw),
        "generation_kvar": float((q_dg.sum() + q_src.sum()) * kw),
        "load_kvar": float(load_q_pu * kw),
    }
    tables: dict[str, Columns] = {
        "buses": buses,
        "dgs": dgs,
        "sources": sources,
        "loads": loads,
        "lines": lines,
        "feeders": feeders,
    }
    return PowerFlowResult(
        case_name=net.case.name,
        status=CONVERGED if history[-1] <= tolerance else ROUNDING_FLOOR,
        iterations=len(history) - 1,
        mismatch_history=history,
        tolerance=tolerance,
        frequency_hz=float(state.nu * net.case.base["f_hz"]),
        solution={name: KeyedTable(columns) for name, columns in tables.items()},
        totals=totals,
        secondary=_secondary_outputs(net, state),
        warnings=warnings,
        timings_s={**timings, "report": time.perf_counter() - started},
        state=state,
    )


def _bus_table(net: Network, state: State) -> tuple[Columns, list[str]]:
    """Every node's voltage, and a warning for each outside its [vmin_pu, vmax_pu]."""
    vmag, ids = state.vm_pu, net.node_id_array
    buses = {
        "id": net.node_ids,
        "v_pu": vmag,
        "angle_deg": np.degrees(state.theta_rad),
        "v_kv": vmag * net.node_v_base_kv,
    }
    warnings = [
        f"bus {ids[i]}: |V| = {vmag[i]:.4f} p.u. outside [{net.vmin_pu[i]:g}, {net.vmax_pu[i]:g}]"
        for i in np.flatnonzero(_outside(vmag, net.vmin_pu, net.vmax_pu))
    ]
    return buses, warnings


def _unit_table(form: Formulation, state: State, kw: float) -> tuple[Columns, list[str], FloatArray, FloatArray]:
    """Each grid-forming unit's output and loading, its rating warnings, and its (P, Q) in p.u."""
    net, units = form.net, form.net.units
    p_dg, q_dg = form.unit_injection(state)
    s_dg = np.hypot(p_dg, q_dg)
    dgs = {
        "id": units.ids,
        "control": np.array([kind.name for kind in kinds.unit_kinds(units.control)], dtype=str),
        "node": net.node_id_array[units.node],
        "p_kw": p_dg * kw,
        "q_kvar": q_dg * kw,
        "s_kva": s_dg * kw,
        "v_pu": state.vm_pu[units.node],
        "loading_pct": 100.0 * s_dg / units.s_max_pu,  # nan without s_max_kva (null in JSON)
    }
    return dgs, rating_warnings(units.ids, s_dg, units.s_max_pu, kw), p_dg, q_dg


def _load_table(form: Formulation, state: State, kw: float) -> tuple[Columns, float, float]:
    """Every load's draw in the case's order, and the total (P, Q) in p.u. they draw."""
    net = form.net
    ids, pl, il = net.node_id_array, net.power_loads, net.impedance_loads
    p_load, q_load = form.power_loads(state)
    s_imp = state.vm_pu[il.node] ** 2 * form.admittance.impedance_load_admittance(state.nu).conj()
    order = net.load_order
    loads = {
        "id": np.array(pl.ids + il.ids, dtype=object)[order],
        "bus": np.concatenate([ids[pl.node], ids[il.node]])[order],
        "p_kw": np.concatenate([p_load, s_imp.real])[order] * kw,
        "q_kvar": np.concatenate([q_load, s_imp.imag])[order] * kw,
    }
    return loads, p_load.sum() + s_imp.real.sum(), q_load.sum() + s_imp.imag.sum()


def _source_table(net: Network, leftover: ComplexArray, kw: float) -> tuple[Columns, list[str], FloatArray, FloatArray]:
    """Each source's output (the sources holding a node's |V| share what it leaves over
    equally: its Q, and its P where they hold the angle too), a warning for each source
    outside its reactive limits, and (P, Q) in p.u."""
    src = net.sources
    source_kinds = kinds.source_kinds(src.kind)
    holds_v = np.array([kind.fixes_v for kind in source_kinds], dtype=bool)
    holds_angle = np.array([kind.fixes_angle for kind in source_kinds], dtype=bool)
    limited = np.array([kind.q_limited for kind in source_kinds], dtype=bool)
    sharers = np.bincount(src.node[holds_v], minlength=net.n_node)
    share = leftover[src.node] / np.maximum(sharers[src.node], 1)
    p_src = np.where(holds_angle, share.real, src.p_pu)
    q_src = np.where(holds_v, share.imag, src.q_pu)
    sources = {
        "id": src.ids,
        "kind": src.kind,
        "bus": net.node_id_array[src.node],
        "p_kw": p_src * kw,
        "q_kvar": q_src * kw,
    }
    warnings = [
        f"source {src.ids[k]}: Q = {q_src[k] * kw:.3f} kvar outside its limits"
        for k in np.flatnonzero(limited & _outside(q_src, src.q_min_pu, src.q_max_pu))
    ]
    return sources, warnings, p_src, q_src


def _branch_tables(
    net: Network, v: ComplexArray, nu: float, kw: float
) -> tuple[Columns, Columns, list[str], FloatArray]:
    """The flows at both ends of every line and feeder, a warning for each line over its
    s_max_kva, and every branch's loss in p.u."""
    br, ids = net.branches, net.node_id_array
    yff, yft, ytf, ytt = (re + 1j * im for re, im in branch_parts(br, nu))
    vf, vt = v[br.f], v[br.t]
    s_from = vf * (yff * vf + yft * vt).conj()
    s_to = vt * (ytf * vf + ytt * vt).conj()
    loss_pu = s_from.real + s_to.real
    line_loading = 100.0 * np.maximum(np.abs(s_from), np.abs(s_to)) / br.s_max_pu
    columns: Columns = {
        "id": br.element_ids,
        "from": ids[br.f],
        "to": ids[br.t],
        "p_from_kw": s_from.real * kw,
        "q_from_kvar": s_from.imag * kw,
        "p_to_kw": s_to.real * kw,
        "q_to_kvar": s_to.imag * kw,
        "loss_kw": loss_pu * kw,
    }
    if not np.isnan(br.s_max_pu).all():
        columns["loading_pct"] = line_loading
    lines = {name: values[: br.n_lines] for name, values in columns.items()}
    feeders = {name: values[br.n_lines :] for name, values in columns.items()}
    warnings = [
        f"line {br.ids[k]}: loading {line_loading[k]:.1f} % of s_max_kva"
        for k in np.flatnonzero(line_loading > 100.0 + 1e-9)
    ]
    return lines, feeders, warnings, loss_pu


def _implausible_voltage(net: Network, vmag: FloatArray) -> list[str]:
    """A warning (listed first) when the lowest |V| is far below any operating point."""
    lowest = int(np.argmin(vmag))
    if vmag[lowest] >= IMPLAUSIBLE_V_PU:
        return []
    return [
        f"bus {net.node_id_array[lowest]}: |V| = {vmag[lowest]:.4f} p.u., far below any plausible operating point "
        f"(< {IMPLAUSIBLE_V_PU:g}): most likely a low-voltage solution of the power-flow equations; try "
        "another start (--init file, flat or dc)"
    ]


def _floor_warning(mismatch_pu: float, tolerance: float, floor_pu: float) -> list[str]:
    """Why a mismatch above the tolerance was accepted: it stopped at the rounding floor."""
    if mismatch_pu <= tolerance:
        return []
    return [
        f"converged to {mismatch_pu:.3g} p.u., not the tolerance {tolerance:g} p.u.: the mismatch stopped "
        f"falling at the rounding floor of this network ({floor_pu:.3g} p.u.: its largest admittance row sums "
        f"to {floor_pu / np.finfo(float).eps:.3g} p.u., a near-zero impedance, and Y V cannot be computed "
        "more exactly than machine precision times that)"
    ]


def _secondary_outputs(net: Network, state: State) -> dict[str, Any] | None:
    """The secondary control's outputs: u_w of the frequency restoration, each u_v."""
    sec = net.secondary
    if sec is None:
        return None
    return {
        "u_w": float(devices.secondary_u_w_rad_s(state.theta_rad[sec.node], sec.angle0_rad, sec.ki)),
        "u_v": {bus: float(state.u_v_pu[k]) for k, bus in enumerate(sec.restore_ids)},
        "frequency_bus": net.node_ids[sec.node],
    }
