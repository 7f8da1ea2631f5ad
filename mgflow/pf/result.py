"""The solved operating point, in the units users read (kW, kvar, degrees, Hz)."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mgflow import devices
from mgflow.errors import CaseError
from mgflow.network import HIERARCHICAL, FloatArray, branch_admittances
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
    n = net.n_node
    # At slack and pv nodes the mismatch is what those sources must inject.
    leftover, v, _ = form._complex_mismatch(state)
    vmag = state.vm_pu
    ids = net.node_id_array
    warnings: list[str] = []

    buses = {
        "id": net.node_ids,
        "v_pu": vmag,
        "angle_deg": np.degrees(state.theta_rad),
        "v_kv": vmag * net.node_v_base_kv,
    }
    for i in np.flatnonzero(_outside(vmag, net.vmin_pu, net.vmax_pu)):
        warnings.append(f"bus {ids[i]}: |V| = {vmag[i]:.4f} p.u. outside [{net.vmin_pu[i]:g}, {net.vmax_pu[i]:g}]")

    p_dg, q_dg = form.unit_injection(state)
    units = net.units
    s_dg = np.hypot(p_dg, q_dg)
    loading = 100.0 * s_dg / units.s_max_pu
    dgs = {
        "id": units.ids,
        "control": np.where(units.control == HIERARCHICAL, "hierarchical", "droop"),
        "node": ids[units.node],
        "p_kw": p_dg * kw,
        "q_kvar": q_dg * kw,
        "s_kva": s_dg * kw,
        "v_pu": vmag[units.node],
        "loading_pct": loading,  # nan without s_max_kva (null in JSON)
    }
    warnings += rating_warnings(units.ids, s_dg, units.s_max_pu, kw)

    p_load, q_load = form.power_loads(state)
    pl, il = net.power_loads, net.impedance_loads
    s_imp = vmag[il.node] ** 2 * form.admittance.impedance_load_admittance(state.nu).conj()
    order = net.load_order
    loads = {
        "id": np.array(pl.ids + il.ids, dtype=object)[order],
        "bus": np.concatenate([ids[pl.node], ids[il.node]])[order],
        "p_kw": np.concatenate([p_load, s_imp.real])[order] * kw,
        "q_kvar": np.concatenate([q_load, s_imp.imag])[order] * kw,
    }

    # The slack and pv sources of a node share what it leaves over equally.
    src = net.sources
    kind = np.array(src.kind, dtype=object)
    sharers = np.bincount(src.node[(kind == "slack") | (kind == "pv")], minlength=n)
    share = leftover[src.node] / np.maximum(sharers[src.node], 1)
    p_src = np.where(kind == "slack", share.real, src.p_pu)
    q_src = np.where(kind == "pq", src.q_pu, share.imag)
    sources = {"id": src.ids, "kind": src.kind, "bus": ids[src.node], "p_kw": p_src * kw, "q_kvar": q_src * kw}
    for k in np.flatnonzero((kind == "pv") & _outside(q_src, src.q_min_pu, src.q_max_pu)):
        warnings.append(f"source {src.ids[k]}: Q = {q_src[k] * kw:.3f} kvar outside its limits")

    br = net.branches
    parts, _ = branch_admittances(br, state.nu)
    vf, vt = v[br.f], v[br.t]
    s_from = vf * (parts.yff * vf + parts.yft * vt).conj()
    s_to = vt * (parts.ytf * vf + parts.ytt * vt).conj()
    line_loading = 100.0 * np.maximum(np.abs(s_from), np.abs(s_to)) / br.s_max_pu
    columns: Columns = {
        "id": br.element_ids,
        "from": ids[br.f],
        "to": ids[br.t],
        "p_from_kw": s_from.real * kw,
        "q_from_kvar": s_from.imag * kw,
        "p_to_kw": s_to.real * kw,
        "q_to_kvar": s_to.imag * kw,
        "loss_kw": (s_from.real + s_to.real) * kw,
    }
    if not np.isnan(br.s_max_pu).all():
        columns["loading_pct"] = line_loading
    lines = {name: values[: br.n_lines] for name, values in columns.items()}
    feeders = {name: values[br.n_lines :] for name, values in columns.items()}
    for k in np.flatnonzero(line_loading > 100.0 + 1e-9):
        warnings.append(f"line {br.ids[k]}: loading {line_loading[k]:.1f} % of s_max_kva")
    lowest = int(np.argmin(vmag))
    if vmag[lowest] < IMPLAUSIBLE_V_PU:
        warnings.insert(
            0,
            f"bus {ids[lowest]}: |V| = {vmag[lowest]:.4f} p.u., far below any plausible operating point "
            f"(< {IMPLAUSIBLE_V_PU:g}): most likely a low-voltage solution of the power-flow equations; try "
            "another start (--init file, flat or dc)",
        )
    if history[-1] > tolerance:
        warnings.append(
            f"converged to {history[-1]:.3g} p.u., not the tolerance {tolerance:g} p.u.: the mismatch stopped "
            f"falling at the rounding floor of this network ({floor_pu:.3g} p.u.: its largest admittance row sums "
            f"to {floor_pu / np.finfo(float).eps:.3g} p.u., a near-zero impedance, and Y V cannot be computed "
            "more exactly than machine precision times that)"
        )

    totals = {
        "generation_kw": float((p_dg.sum() + p_src.sum()) * kw),
        "load_kw": float((p_load.sum() + s_imp.real.sum()) * kw),
        "shunt_kw": float(np.sum(net.g_shunt_pu * vmag**2) * kw),
        "loss_kw": float(np.sum(s_from.real + s_to.real) * kw),
        "generation_kvar": float((q_dg.sum() + q_src.sum()) * kw),
        "load_kvar": float((q_load.sum() + s_imp.imag.sum()) * kw),
    }

    secondary = None
    if net.secondary is not None:
        sec = net.secondary
        secondary = {
            "u_w": float(devices.secondary_u_w_rad_s(state.theta_rad[sec.node], sec.angle0_rad, sec.ki)),
            "u_v": {bus: float(state.u_v_pu[k]) for k, bus in enumerate(sec.restore_ids)},
            "frequency_bus": net.node_ids[sec.node],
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
        secondary=secondary,
        warnings=warnings,
        timings_s={**timings, "report": time.perf_counter() - started},
        state=state,
    )
