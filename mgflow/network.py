"""Compile a Case into per-unit arrays and index maps, and the admittance matrix Y(omega).

Nodes are the buses in case order, then one internal node ``<dg id>.c`` for each unit with
a feeder. Branches are the lines, then the feeders. Reactances and susceptances are given
at f* and scale with nu = omega / omega*; resistances and conductances do not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from mgflow.case.model import Case
from mgflow.case.validate import control_node, internal_node_id

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
ComplexArray = NDArray[np.complex128]

DROOP, HIERARCHICAL = 0, 1


@dataclass(frozen=True)
class Branches:
    ids: tuple[str, ...]
    f: IntArray
    t: IntArray
    r_pu: FloatArray
    x_pu: FloatArray  # at f*
    b_pu: FloatArray  # total shunt susceptance at f*
    tap: ComplexArray  # ratio * exp(j shift) at the from end
    s_max_pu: FloatArray  # nan where not given
    n_lines: int  # the first n_lines are lines, the rest feeders


@dataclass(frozen=True)
class PowerLoads:
    ids: tuple[str, ...]
    node: IntArray
    p_pu: FloatArray
    q_pu: FloatArray
    alpha: FloatArray
    beta: FloatArray
    kpf: FloatArray
    kqf: FloatArray


@dataclass(frozen=True)
class ImpedanceLoads:
    ids: tuple[str, ...]
    node: IntArray
    r_pu: FloatArray
    x_pu: FloatArray  # at f*


@dataclass(frozen=True)
class Sources:
    ids: tuple[str, ...]
    node: IntArray
    kind: tuple[str, ...]
    p_pu: FloatArray  # nan for slack
    q_pu: FloatArray  # nan for slack and pv
    v_pu: FloatArray  # nan for pq
    angle_rad: FloatArray  # nan unless slack
    q_min_pu: FloatArray
    q_max_pu: FloatArray


@dataclass(frozen=True)
class Units:
    """Grid-forming units. Gains are in per-unit power per per-unit deviation."""

    ids: tuple[str, ...]
    node: IntArray  # the controlled (filter capacitor) node
    control: IntArray  # DROOP or HIERARCHICAL
    kp_rad_s_w: FloatArray
    kq_v_var: FloatArray
    v_set_pu: FloatArray
    p_set_pu: FloatArray
    q_set_pu: FloatArray
    s_max_pu: FloatArray  # nan where not given
    v_base_v: FloatArray  # line-to-line base of the controlled node
    controller: IntArray  # index of the voltage controller driving it, -1 for none


@dataclass(frozen=True)
class Secondary:
    node: int  # frequency-restoration node
    ki: float
    angle0_rad: float
    restore_node: IntArray  # one per voltage controller
    v_ref_pu: FloatArray
    restore_ids: tuple[str, ...]  # the restored bus ids


@dataclass(frozen=True)
class Network:
    case: Case
    node_ids: tuple[str, ...]
    n_bus: int
    s_base_va: float
    omega_nom_rad_s: float
    node_v_base_kv: FloatArray
    g_shunt_pu: FloatArray
    b_shunt_pu: FloatArray  # at f*
    branches: Branches
    power_loads: PowerLoads
    impedance_loads: ImpedanceLoads
    sources: Sources
    units: Units
    secondary: Secondary | None
    vmin_pu: FloatArray
    vmax_pu: FloatArray

    @property
    def n_node(self) -> int:
        return len(self.node_ids)

    @property
    def frequency_fixed(self) -> bool:
        """A slack (stiff grid) or the secondary frequency control holds omega = omega*."""
        return self.secondary is not None or "slack" in self.sources.kind

    def node_index(self, node_id: str) -> int:
        return self.node_ids.index(node_id)


def _nan(value: Any) -> float:
    return math.nan if value is None else float(value)


def _impedance_pu(row: Mapping[str, Any], z_base_ohm: float, omega_nom: float) -> tuple[float, float, float]:
    """(r, x at f*, total shunt b at f*) in p.u. from the ohm/mH/uF or p.u. keys."""
    r = row["r_pu"] if row.get("r_pu") is not None else (row.get("r_ohm") or 0.0) / z_base_ohm
    if row.get("x_pu") is not None:
        x = row["x_pu"]
    elif row.get("x_ohm") is not None:
        x = row["x_ohm"] / z_base_ohm
    else:
        x = omega_nom * (row.get("l_mh") or 0.0) * 1e-3 / z_base_ohm
    if row.get("b_pu") is not None:
        b = row["b_pu"]
    else:
        b = omega_nom * (row.get("c_uf") or 0.0) * 1e-6 * z_base_ohm
    return float(r), float(x), float(b)


def compile_network(case: Case) -> Network:
    base = case.base
    s_base_va = float(base["s_kva"]) * 1e3
    omega = case.omega_nom_rad_s
    bus_v_kv = {bus["id"]: float(bus.get("v_base_kv") or base["v_kv"]) for bus in case.buses}
    node_ids = [bus["id"] for bus in case.buses]
    node_kv = [bus_v_kv[b] for b in node_ids]
    for dg in case.dgs:
        if dg.get("feeder"):
            node_ids.append(internal_node_id(dg["id"]))
            node_kv.append(bus_v_kv[dg["bus"]])
    index = {node: i for i, node in enumerate(node_ids)}
    v_kv = np.array(node_kv)
    z_base = v_kv**2 / (s_base_va * 1e-6)

    n = len(node_ids)
    g_sh = np.zeros(n)
    b_sh = np.zeros(n)
    for i, bus in enumerate(case.buses):
        g_sh[i] = (bus.get("gs_kw") or 0.0) * 1e3 / s_base_va
        b_sh[i] = (bus.get("bs_kvar") or 0.0) * 1e3 / s_base_va

    branch_rows: list[tuple[str, int, int, Mapping[str, Any]]] = [
        (line["id"], index[line["from"]], index[line["to"]], line) for line in case.lines
    ]
    branch_rows += [
        (f"{dg['id']}.feeder", index[internal_node_id(dg["id"])], index[dg["bus"]], dg["feeder"])
        for dg in case.dgs
        if dg.get("feeder")
    ]
    imp = [_impedance_pu(row, z_base[f], omega) for _, f, _, row in branch_rows]
    branches = Branches(
        ids=tuple(b[0] for b in branch_rows),
        f=np.array([b[1] for b in branch_rows], dtype=np.int64),
        t=np.array([b[2] for b in branch_rows], dtype=np.int64),
        r_pu=np.array([z[0] for z in imp], dtype=float),
        x_pu=np.array([z[1] for z in imp], dtype=float),
        b_pu=np.array([z[2] for z in imp], dtype=float),
        tap=np.array(
            [
                (row.get("tap_ratio") or 1.0) * np.exp(1j * math.radians(row.get("shift_deg") or 0.0))
                for _, _, _, row in branch_rows
            ],
            dtype=complex,
        ),
        s_max_pu=np.array([_nan(row.get("s_max_kva")) * 1e3 / s_base_va for _, _, _, row in branch_rows]),
        n_lines=len(case.lines),
    )

    power = [load for load in case.loads if load.get("p_kw") is not None or load.get("q_kvar") is not None]
    power_loads = PowerLoads(
        ids=tuple(load["id"] for load in power),
        node=np.array([index[load["bus"]] for load in power], dtype=np.int64),
        p_pu=np.array([(load.get("p_kw") or 0.0) * 1e3 / s_base_va for load in power]),
        q_pu=np.array([(load.get("q_kvar") or 0.0) * 1e3 / s_base_va for load in power]),
        alpha=np.array([load["alpha"] for load in power], dtype=float),
        beta=np.array([load["beta"] for load in power], dtype=float),
        kpf=np.array([load["kpf"] for load in power], dtype=float),
        kqf=np.array([load["kqf"] for load in power], dtype=float),
    )
    impedance = [load for load in case.loads if load not in power]
    imp_z = [_impedance_pu(load, z_base[index[load["bus"]]], omega) for load in impedance]
    impedance_loads = ImpedanceLoads(
        ids=tuple(load["id"] for load in impedance),
        node=np.array([index[load["bus"]] for load in impedance], dtype=np.int64),
        r_pu=np.array([z[0] for z in imp_z], dtype=float),
        x_pu=np.array([z[1] for z in imp_z], dtype=float),
    )

    srcs = case.sources
    sources = Sources(
        ids=tuple(s["id"] for s in srcs),
        node=np.array([index[s["bus"]] for s in srcs], dtype=np.int64),
        kind=tuple(s["kind"] for s in srcs),
        p_pu=np.array([_nan(s.get("p_kw")) * 1e3 / s_base_va for s in srcs]),
        q_pu=np.array([_nan(s.get("q_kvar")) * 1e3 / s_base_va for s in srcs]),
        v_pu=np.array([s.get("v_pu") or 1.0 if s["kind"] != "pq" else math.nan for s in srcs]),
        angle_rad=np.array([math.radians(s.get("angle_deg") or 0.0) if s["kind"] == "slack" else math.nan for s in srcs]),
        q_min_pu=np.array([_nan(s.get("q_min_kvar")) * 1e3 / s_base_va for s in srcs]),
        q_max_pu=np.array([_nan(s.get("q_max_kvar")) * 1e3 / s_base_va for s in srcs]),
    )

    secondary = case.secondary
    controllers = list(secondary.get("voltage") or []) if secondary else []
    driver = {dg_id: k for k, c in enumerate(controllers) for dg_id in c["dgs"]}
    dgs = case.dgs
    units = Units(
        ids=tuple(dg["id"] for dg in dgs),
        node=np.array([index[control_node(dg)] for dg in dgs], dtype=np.int64),
        control=np.array([HIERARCHICAL if dg["control"] == "hierarchical" else DROOP for dg in dgs], dtype=np.int64),
        kp_rad_s_w=np.array([dg["kp"] for dg in dgs], dtype=float),
        kq_v_var=np.array([dg["kq"] for dg in dgs], dtype=float),
        v_set_pu=np.array([dg["v_set_pu"] for dg in dgs], dtype=float),
        p_set_pu=np.array([dg["p_set_kw"] * 1e3 / s_base_va for dg in dgs], dtype=float),
        q_set_pu=np.array([dg["q_set_kvar"] * 1e3 / s_base_va for dg in dgs], dtype=float),
        s_max_pu=np.array([_nan(dg.get("s_max_kva")) * 1e3 / s_base_va for dg in dgs]),
        v_base_v=np.array([bus_v_kv[dg["bus"]] * 1e3 for dg in dgs], dtype=float),
        controller=np.array([driver.get(dg["id"], -1) for dg in dgs], dtype=np.int64),
    )
    sec = None
    if secondary:
        freq = secondary["frequency"]
        sec = Secondary(
            node=index[freq["bus"]],
            ki=float(freq["ki"]),
            angle0_rad=math.radians(freq["angle0_deg"]),
            restore_node=np.array([index[c["bus"]] for c in controllers], dtype=np.int64),
            v_ref_pu=np.array([c["v_ref_pu"] for c in controllers], dtype=float),
            restore_ids=tuple(c["bus"] for c in controllers),
        )
    vmin = np.full(n, math.nan)
    vmax = np.full(n, math.nan)
    for i, bus in enumerate(case.buses):
        vmin[i] = _nan(bus.get("vmin_pu"))
        vmax[i] = _nan(bus.get("vmax_pu"))
    return Network(
        case=case,
        node_ids=tuple(node_ids),
        n_bus=len(case.buses),
        s_base_va=s_base_va,
        omega_nom_rad_s=omega,
        node_v_base_kv=v_kv,
        g_shunt_pu=g_sh,
        b_shunt_pu=b_sh,
        branches=branches,
        power_loads=power_loads,
        impedance_loads=impedance_loads,
        sources=sources,
        units=units,
        secondary=sec,
        vmin_pu=vmin,
        vmax_pu=vmax,
    )


@dataclass(frozen=True)
class BranchAdmittances:
    """The four entries of each branch's two-port admittance, and their d/dnu."""

    yff: ComplexArray
    yft: ComplexArray
    ytf: ComplexArray
    ytt: ComplexArray


def branch_admittances(br: Branches, nu: float) -> tuple[BranchAdmittances, BranchAdmittances]:
    """MATPOWER's branch model (tap at the from end), reactances scaled by nu."""
    z = br.r_pu + 1j * nu * br.x_pu
    ys = 1.0 / z
    dys = -1j * br.x_pu * ys**2
    tap = br.tap
    tap2 = (tap * tap.conj()).real
    ytt = ys + 0.5j * nu * br.b_pu
    dytt = dys + 0.5j * br.b_pu
    value = BranchAdmittances(ytt / tap2, -ys / tap.conj(), -ys / tap, ytt)
    deriv = BranchAdmittances(dytt / tap2, -dys / tap.conj(), -dys / tap, dytt)
    return value, deriv


class Admittance:
    """Y(nu) and dY/dnu on a fixed sparsity pattern, refilled in O(nnz) per frequency."""

    def __init__(self, net: Network) -> None:
        br, il = net.branches, net.impedance_loads
        n = net.n_node
        nodes = np.arange(n)
        rows = np.concatenate([br.f, br.f, br.t, br.t, nodes])
        cols = np.concatenate([br.f, br.t, br.f, br.t, nodes])
        linear = rows * n + cols
        unique, self._slot = np.unique(linear, return_inverse=True)
        self._n = n
        self._nnz = len(unique)
        self._indices = (unique % n).astype(np.int32)
        counts = np.bincount(unique // n, minlength=n)
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self._net = net
        self._il_node = il.node
        self._cache: dict[float, tuple[sp.csr_matrix, sp.csr_matrix]] = {}

    def _shunt(self, nu: float) -> tuple[ComplexArray, ComplexArray]:
        net = self._net
        il = net.impedance_loads
        y_load = 1.0 / (il.r_pu + 1j * nu * il.x_pu)
        dy_load = -1j * il.x_pu * y_load**2
        n = self._n
        shunt = net.g_shunt_pu + 1j * nu * net.b_shunt_pu + accumulate(il.node, y_load, n)
        dshunt = 1j * net.b_shunt_pu + accumulate(il.node, dy_load, n)
        return shunt, dshunt

    def _matrix(self, parts: BranchAdmittances, shunt: ComplexArray) -> sp.csr_matrix:
        values = np.concatenate([parts.yff, parts.yft, parts.ytf, parts.ytt, shunt])
        data = np.bincount(self._slot, weights=values.real, minlength=self._nnz) + 1j * np.bincount(
            self._slot, weights=values.imag, minlength=self._nnz
        )
        return sp.csr_matrix((data, self._indices, self._indptr), shape=(self._n, self._n))

    def at(self, nu: float) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """(Y, dY/dnu) at nu; the last frequency asked for is kept."""
        cached = self._cache.get(nu)
        if cached is not None:
            return cached
        value, deriv = branch_admittances(self._net.branches, nu)
        shunt, dshunt = self._shunt(nu)
        result = (self._matrix(value, shunt), self._matrix(deriv, dshunt))
        self._cache = {nu: result}
        return result


def accumulate(index: IntArray, values: ComplexArray, n: int) -> ComplexArray:
    return np.bincount(index, weights=values.real, minlength=n) + 1j * np.bincount(index, weights=values.imag, minlength=n)
