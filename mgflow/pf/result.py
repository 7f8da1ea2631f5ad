"""The solved operating point, in the units users read (kW, kvar, degrees, Hz)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from mgflow import devices
from mgflow.network import accumulate, branch_admittances
from mgflow.pf.formulation import Formulation, State

if TYPE_CHECKING:
    import pandas as pd


@dataclass(frozen=True)
class PowerFlowResult:
    """Everything ``mgflow solve`` reports; ``to_dict`` is the JSON of ``--json``."""

    case_name: str
    converged: bool
    iterations: int
    mismatch_history: list[float]
    tolerance: float
    frequency_hz: float
    buses: list[dict[str, Any]]
    dgs: list[dict[str, Any]]
    sources: list[dict[str, Any]]
    loads: list[dict[str, Any]]
    lines: list[dict[str, Any]]
    feeders: list[dict[str, Any]]
    totals: dict[str, float]
    secondary: dict[str, Any] | None
    warnings: list[str]
    timings_s: dict[str, float] = field(default_factory=dict)
    state: State | None = field(default=None, repr=False, compare=False)

    @property
    def loss_kw(self) -> float:
        return self.totals["loss_kw"]

    def bus(self, bus_id: str) -> dict[str, Any]:
        for bus in self.buses:
            if bus["id"] == bus_id:
                return bus
        raise KeyError(bus_id)

    def dg(self, dg_id: str) -> dict[str, Any]:
        for dg in self.dgs:
            if dg["id"] == dg_id:
                return dg
        raise KeyError(dg_id)

    def to_dict(self) -> dict[str, Any]:
        return {
            "case": self.case_name,
            "converged": self.converged,
            "iterations": self.iterations,
            "mismatch_history": self.mismatch_history,
            "tolerance": self.tolerance,
            "frequency_hz": self.frequency_hz,
            "buses": self.buses,
            "dgs": self.dgs,
            "sources": self.sources,
            "loads": self.loads,
            "lines": self.lines,
            "feeders": self.feeders,
            "totals": self.totals,
            "loss_kw": self.loss_kw,
            "secondary": self.secondary,
            "warnings": self.warnings,
            "timings_s": self.timings_s,
        }

    def to_frames(self) -> dict[str, pd.DataFrame]:
        """One pandas DataFrame per table, indexed by id."""
        import pandas as pd

        tables = {
            "buses": self.buses,
            "dgs": self.dgs,
            "sources": self.sources,
            "loads": self.loads,
            "lines": self.lines,
            "feeders": self.feeders,
        }
        frames = {name: pd.DataFrame(rows).set_index("id") if rows else pd.DataFrame() for name, rows in tables.items()}
        frames["convergence"] = pd.DataFrame(
            {"iteration": range(len(self.mismatch_history)), "mismatch_pu": self.mismatch_history}
        ).set_index("iteration")
        return frames


def _kw(value_pu: float, s_base_va: float) -> float:
    return float(value_pu) * s_base_va / 1e3


def build_result(
    form: Formulation,
    state: State,
    history: list[float],
    tolerance: float,
    timings: dict[str, float],
) -> PowerFlowResult:
    net = form.net
    s_base = net.s_base_va
    n = net.n_node
    y, _ = form.admittance.at(state.nu)
    v = state.vm_pu * np.exp(1j * state.theta_rad)
    s_net = v * (y @ v).conj()
    vmag, vang = state.vm_pu, np.degrees(state.theta_rad)
    warnings: list[str] = []

    buses = []
    for i, node in enumerate(net.node_ids):
        row: dict[str, Any] = {"id": node, "v_pu": float(vmag[i]), "angle_deg": float(vang[i])}
        row["v_kv"] = float(vmag[i] * net.node_v_base_kv[i])
        buses.append(row)
        lo, hi = net.vmin_pu[i], net.vmax_pu[i]
        if (not math.isnan(lo) and vmag[i] < lo - 1e-9) or (not math.isnan(hi) and vmag[i] > hi + 1e-9):
            warnings.append(f"bus {node}: |V| = {vmag[i]:.4f} p.u. outside [{lo:g}, {hi:g}]")

    p_dg, q_dg = form.unit_injection(state)
    units = net.units
    dgs = []
    for k, dg_id in enumerate(units.ids):
        s_kva = math.hypot(p_dg[k], q_dg[k]) * s_base / 1e3
        s_max = float(units.s_max_pu[k]) * s_base / 1e3
        loading = float(100.0 * s_kva / s_max) if not math.isnan(s_max) else None
        dgs.append(
            {
                "id": dg_id,
                "control": "hierarchical" if units.control[k] else "droop",
                "node": net.node_ids[units.node[k]],
                "p_kw": _kw(p_dg[k], s_base),
                "q_kvar": _kw(q_dg[k], s_base),
                "s_kva": s_kva,
                "v_pu": float(vmag[units.node[k]]),
                "loading_pct": loading,
            }
        )
        if loading is not None and loading > 100.0 + 1e-9:
            warnings.append(f"unit {dg_id}: S = {s_kva:.3f} kVA exceeds s_max_kva {s_max:g} ({loading:.1f} %)")

    p_load, q_load = form.power_loads(state)
    pl, il = net.power_loads, net.impedance_loads
    loads = [
        {"id": pl.ids[k], "bus": net.node_ids[pl.node[k]], "p_kw": _kw(p_load[k], s_base), "q_kvar": _kw(q_load[k], s_base)}
        for k in range(len(pl.ids))
    ]
    y_imp = 1.0 / (il.r_pu + 1j * state.nu * il.x_pu)
    s_imp = vmag[il.node] ** 2 * y_imp.conj()
    loads += [
        {"id": il.ids[k], "bus": net.node_ids[il.node[k]], "p_kw": _kw(s_imp[k].real, s_base), "q_kvar": _kw(s_imp[k].imag, s_base)}
        for k in range(len(il.ids))
    ]
    order = {load["id"]: i for i, load in enumerate(net.case.loads)}
    loads.sort(key=lambda row: order[row["id"]])

    # What slack and pv sources inject is what the node balance leaves over.
    s_load_node = accumulate(pl.node, p_load + 1j * q_load, n)
    s_known = form.fixed_injection_pu + accumulate(units.node, p_dg + 1j * q_dg, n)
    leftover = s_net + s_load_node - s_known
    src = net.sources
    sources = []
    for k, src_id in enumerate(src.ids):
        node, kind = src.node[k], src.kind[k]
        sharers = [j for j in range(len(src.ids)) if src.node[j] == node and src.kind[j] in ("slack", "pv")]
        share = leftover[node] / len(sharers) if sharers else 0.0
        p = src.p_pu[k] if kind in ("pv", "pq") else share.real
        q = src.q_pu[k] if kind == "pq" else share.imag
        sources.append({"id": src_id, "kind": kind, "bus": net.node_ids[node], "p_kw": _kw(p, s_base), "q_kvar": _kw(q, s_base)})
        if kind == "pv":
            q_min, q_max = src.q_min_pu[k], src.q_max_pu[k]
            if (not math.isnan(q_min) and q < q_min - 1e-9) or (not math.isnan(q_max) and q > q_max + 1e-9):
                warnings.append(f"source {src_id}: Q = {_kw(q, s_base):.3f} kvar outside its limits")

    br = net.branches
    parts, _ = branch_admittances(br, state.nu)
    vf, vt = v[br.f], v[br.t]
    s_from = vf * (parts.yff * vf + parts.yft * vt).conj()
    s_to = vt * (parts.ytf * vf + parts.ytt * vt).conj()
    flows = []
    for k, br_id in enumerate(br.ids):
        row = {
            "id": br_id if k < br.n_lines else br_id.removesuffix(".feeder"),
            "from": net.node_ids[br.f[k]],
            "to": net.node_ids[br.t[k]],
            "p_from_kw": _kw(s_from[k].real, s_base),
            "q_from_kvar": _kw(s_from[k].imag, s_base),
            "p_to_kw": _kw(s_to[k].real, s_base),
            "q_to_kvar": _kw(s_to[k].imag, s_base),
            "loss_kw": _kw(s_from[k].real + s_to[k].real, s_base),
        }
        s_max = br.s_max_pu[k]
        if not math.isnan(s_max):
            loading = float(100.0 * max(abs(s_from[k]), abs(s_to[k])) / s_max)
            row["loading_pct"] = loading
            if loading > 100.0 + 1e-9:
                warnings.append(f"line {br_id}: loading {loading:.1f} % of s_max_kva")
        flows.append(row)

    loss = float(np.sum(s_from.real + s_to.real))
    generation = sum(d["p_kw"] for d in dgs) + sum(s["p_kw"] for s in sources)
    demand = sum(load["p_kw"] for load in loads)
    shunt_kw = _kw(float(np.sum(net.g_shunt_pu * vmag**2)), s_base)
    totals = {
        "generation_kw": generation,
        "load_kw": demand,
        "shunt_kw": shunt_kw,
        "loss_kw": _kw(loss, s_base),
        "generation_kvar": sum(d["q_kvar"] for d in dgs) + sum(s["q_kvar"] for s in sources),
        "load_kvar": sum(load["q_kvar"] for load in loads),
    }

    secondary = None
    if net.secondary is not None:
        sec = net.secondary
        delta_m = state.theta_rad[sec.node]
        secondary = {
            "u_w": float(devices.secondary_u_w_rad_s(delta_m, sec.angle0_rad, sec.ki)),
            "u_v": {bus: float(state.u_v_pu[k]) for k, bus in enumerate(sec.restore_ids)},
            "frequency_bus": net.node_ids[sec.node],
        }

    return PowerFlowResult(
        case_name=net.case.name,
        converged=True,
        iterations=len(history) - 1,
        mismatch_history=history,
        tolerance=tolerance,
        frequency_hz=float(state.nu * net.case.base["f_hz"]),
        buses=buses,
        dgs=dgs,
        sources=sources,
        loads=loads,
        lines=[row for k, row in enumerate(flows) if k < br.n_lines],
        feeders=[row for k, row in enumerate(flows) if k >= br.n_lines],
        totals=totals,
        secondary=secondary,
        warnings=warnings,
        timings_s=timings,
        state=state,
    )
