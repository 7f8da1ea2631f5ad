"""Compile a Case into per-unit arrays and index maps, and the admittance matrix Y(omega).

Nodes are the buses in case order, then one internal node ``<dg id>.c`` for each unit with
a feeder. Branches are the lines, then the feeders. Reactances and susceptances are given
at f* and scale with nu = omega / omega*; resistances and conductances do not.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from mgflow import elements, kinds
from mgflow.case.model import Case
from mgflow.case.validate import control_node, internal_node_id, one_network
from mgflow.errors import CaseError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
# numpy's stubs lose complex dtypes through arithmetic (1 / z is "float64" to mypy).
ComplexArray = NDArray[Any]

DROOP, HIERARCHICAL = kinds.UNIT_KINDS["droop"].code, kinds.UNIT_KINDS["hierarchical"].code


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
    distributed: NDArray[np.bool_]  # lines of model distributed: r, x, b are their totals

    @property
    def element_ids(self) -> list[str]:
        """The id of the line, or of the unit whose feeder it is."""
        return [b.removesuffix(".feeder") if k >= self.n_lines else b for k, b in enumerate(self.ids)]


@dataclass(frozen=True)
class PowerLoads:
    """Loads drawing power by a law of |V| and nu (``mgflow.kinds.LOAD_KINDS``), grouped by kind."""

    ids: tuple[str, ...]
    node: IntArray
    p_pu: FloatArray
    q_pu: FloatArray
    alpha: FloatArray
    beta: FloatArray
    kpf: FloatArray
    kqf: FloatArray
    groups: tuple[tuple[str, int, int], ...]  # (kind, first row, past the last), in registry order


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
    control: IntArray  # the code of its kind (mgflow.kinds.UNIT_KINDS)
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
    start_v_pu: FloatArray  # the case's start values (--init file), nan where not given
    start_angle_rad: FloatArray
    load_order: IntArray  # power loads then impedance loads -> case order

    @cached_property
    def node_id_array(self) -> NDArray[np.object_]:
        return np.array(self.node_ids, dtype=object)

    @property
    def n_node(self) -> int:
        return len(self.node_ids)

    @property
    def frequency_fixed(self) -> bool:
        """A slack (stiff grid) or the secondary frequency control holds omega = omega*."""
        return self.secondary is not None or any(kinds.SOURCE_KINDS[k].fixes_angle for k in self.sources.kind)

    @cached_property
    def roles(self) -> NodeRoles:
        """Which node quantities the sources and the control mode fix."""
        src = self.sources
        slack = np.zeros(self.n_node, dtype=bool)
        fixed_v = np.zeros(self.n_node, dtype=bool)
        for node, kind in zip(src.node, src.kind, strict=True):
            slack[node] |= kinds.SOURCE_KINDS[kind].fixes_angle
            fixed_v[node] |= kinds.SOURCE_KINDS[kind].fixes_v
        # Droop units alone leave the frequency free and fix the first unit's angle (eq. 2.33).
        reference = None if self.frequency_fixed else int(self.units.node[0])
        free_angle = ~slack
        if reference is not None:
            free_angle[reference] = False
        vm = np.ones(self.n_node)
        given = ~np.isnan(src.v_pu)
        vm[src.node[given]] = src.v_pu[given]
        theta = np.zeros(self.n_node)
        is_slack = np.array([kinds.SOURCE_KINDS[k].fixes_angle for k in src.kind], dtype=bool)
        theta[src.node[is_slack]] = src.angle_rad[is_slack]
        return NodeRoles(slack, fixed_v, free_angle, reference, vm, theta)


@dataclass(frozen=True)
class NodeRoles:
    slack: NDArray[np.bool_]  # |V| and angle fixed by a slack source
    fixed_v: NDArray[np.bool_]  # |V| fixed by a slack or pv source
    free_angle: NDArray[np.bool_]  # angle unknown
    reference: int | None  # the node whose angle is held at 0, in a droop-only island
    vm_pu: FloatArray  # the fixed magnitudes (1 elsewhere)
    theta_rad: FloatArray  # the fixed angles (0 elsewhere)


def _columns(rows: Sequence[Mapping[str, Any]], *keys: str) -> FloatArray:
    """The numeric keys of every row as a (rows, keys) array; absent keys are nan.

    Validated rows of one table carry the same schema keys (None when absent), so plain
    item access works whenever the schema gives that table all of ``keys``.
    """
    if not rows:
        return np.zeros((0, len(keys)))
    first = rows[0]
    if all(key in first for key in keys):
        get = operator.itemgetter(*keys)
        values = [get(row) for row in rows]
    else:
        values = [tuple(row.get(key) for key in keys) for row in rows]
    return np.array(values, dtype=float).reshape(len(rows), len(keys))


def _given(values: FloatArray, default: float = 0.0) -> FloatArray:
    return np.where(np.isnan(values), default, values)


_IMPEDANCE_KEYS = ("r_pu", "r_ohm", "x_pu", "x_ohm", "l_mh", "b_pu", "c_uf")


def _impedances_pu(columns: FloatArray, z_base_ohm: FloatArray, omega_nom: float) -> FloatArray:
    """(r, x at f*, total shunt b at f*) in p.u. per row, from the columns of _IMPEDANCE_KEYS."""
    r_pu, r_ohm, x_pu, x_ohm, l_mh, b_pu, c_uf = columns.T[:7]
    # One key of each kind is given (validation): the others are nan and drop out.
    r = np.fmax(r_pu, r_ohm / z_base_ohm)
    x = np.fmax(np.fmax(x_pu, x_ohm / z_base_ohm), omega_nom * 1e-3 * l_mh / z_base_ohm)
    b = np.fmax(b_pu, omega_nom * 1e-6 * c_uf * z_base_ohm)
    return _given(np.stack([r, x, b]))


@dataclass(frozen=True)
class _Nodes:
    """The nodes of a case: its buses, then each unit's filter-capacitor node behind a feeder."""

    ids: list[str]
    index: dict[str, int]
    n_bus: int
    bus_v_kv: FloatArray  # the buses' voltage bases (nan where none)
    v_kv: FloatArray  # every node's
    z_base_ohm: FloatArray
    with_feeder: list[Mapping[str, Any]]  # the units behind a feeder, in case order


def _nodes(case: Case, s_base_va: float) -> _Nodes:
    base, buses = case.base, case.buses
    bus_v_kv = _given(
        _columns(buses, "v_base_kv")[:, 0],
        # Without a voltage base (a p.u.-only MATPOWER case) kV is nan: not reported.
        float(base["v_kv"]) if base.get("v_kv") is not None else math.nan,
    )
    ids = [bus["id"] for bus in buses]
    with_feeder = [dg for dg in case.dgs if dg.get("feeder")]
    ids += [internal_node_id(dg["id"]) for dg in with_feeder]
    index = {node: i for i, node in enumerate(ids)}
    behind = np.array([index[dg["bus"]] for dg in with_feeder], dtype=np.int64)
    v_kv = np.concatenate([bus_v_kv, bus_v_kv[behind]])
    return _Nodes(ids, index, len(buses), bus_v_kv, v_kv, v_kv**2 / (s_base_va * 1e-6), with_feeder)


def _branches_and_impedance_loads(case: Case, nodes: _Nodes, kw: float) -> tuple[Branches, ImpedanceLoads]:
    """Lines and feeders (MATPOWER's branch: a tap at the from end; feeders have none) and
    the impedance loads, converted in one pass, each on the base of its (from) node."""
    index = nodes.index
    lines, with_feeder = case.lines, nodes.with_feeder
    line_f = np.array([index[line["from"]] for line in lines], dtype=np.int64)
    line_t = np.array([index[line["to"]] for line in lines], dtype=np.int64)
    feeder_f = np.array([index[internal_node_id(dg["id"])] for dg in with_feeder], dtype=np.int64)
    feeder_t = np.array([index[dg["bus"]] for dg in with_feeder], dtype=np.int64)
    feeders = [dg["feeder"] for dg in with_feeder]
    impedance = [load for load in case.loads if kinds.load_model(load) == kinds.IMPEDANCE_LOAD]
    imp_node = np.array([index[load["bus"]] for load in impedance], dtype=np.int64)
    line_cols = _columns(lines, *_IMPEDANCE_KEYS, "tap_ratio", "shift_deg", "s_max_kva")
    distributed = np.array([line.get("model") == "distributed" for line in lines], dtype=bool)
    if distributed.any():
        # A distributed line is carried by its totals (the exact law spreads them again).
        length, r_km, l_km, c_km = _columns(lines, "length_km", "r_ohm_per_km", "l_mh_per_km", "c_uf_per_km").T
        for column, per_km in ((_IMPEDANCE_KEYS.index("r_ohm"), _given(r_km)), (_IMPEDANCE_KEYS.index("l_mh"), l_km),
                               (_IMPEDANCE_KEYS.index("c_uf"), c_km)):  # fmt: skip
            line_cols[distributed, column] = (per_km * length)[distributed]
    parts = (line_cols[:, :7], _columns(feeders, *_IMPEDANCE_KEYS), _columns(impedance, *_IMPEDANCE_KEYS))
    z_all = _impedances_pu(
        np.vstack(parts), nodes.z_base_ohm[np.concatenate([line_f, feeder_f, imp_node])], case.omega_nom_rad_s
    )
    n_line, n_feeder = len(lines), len(feeders)
    line_imp, feeder_imp, imp_z = z_all[:, :n_line], z_all[:, n_line : n_line + n_feeder], z_all[:, n_line + n_feeder :]
    ratio, shift_deg, line_s_max = line_cols[:, 7:].T
    branches = Branches(
        ids=tuple(line["id"] for line in lines) + tuple(f"{dg['id']}.feeder" for dg in with_feeder),
        f=np.concatenate([line_f, feeder_f]),
        t=np.concatenate([line_t, feeder_t]),
        r_pu=np.concatenate([line_imp[0], feeder_imp[0]]),
        x_pu=np.concatenate([line_imp[1], feeder_imp[1]]),
        b_pu=np.concatenate([line_imp[2], feeder_imp[2]]),
        tap=np.concatenate([ratio * np.exp(1j * np.radians(shift_deg)), np.ones(n_feeder)]).astype(complex),
        s_max_pu=np.concatenate([line_s_max * kw, np.full(n_feeder, math.nan)]),
        n_lines=n_line,
        distributed=np.concatenate([distributed, np.zeros(n_feeder, dtype=bool)]),
    )
    loads = ImpedanceLoads(ids=tuple(load["id"] for load in impedance), node=imp_node, r_pu=imp_z[0], x_pu=imp_z[1])
    return branches, loads


def _power_loads(case: Case, index: dict[str, int], kw: float) -> PowerLoads:
    by_kind = {name: [load for load in case.loads if kinds.load_model(load) == name] for name in kinds.LOAD_KINDS}
    power = [load for rows in by_kind.values() for load in rows]
    stops = np.cumsum([len(rows) for rows in by_kind.values()])
    groups = tuple(
        (name, int(stop) - len(rows), int(stop))
        for (name, rows), stop in zip(by_kind.items(), stops, strict=True)
        if rows
    )
    p, q, alpha, beta, kpf, kqf = _columns(power, "p_kw", "q_kvar", "alpha", "beta", "kpf", "kqf").T
    return PowerLoads(
        ids=tuple(load["id"] for load in power),
        node=np.array([index[load["bus"]] for load in power], dtype=np.int64),
        p_pu=_given(p) * kw,
        q_pu=_given(q) * kw,
        alpha=alpha,
        beta=beta,
        kpf=kpf,
        kqf=kqf,
        groups=groups,
    )


def _sources(case: Case, index: dict[str, int], kw: float) -> Sources:
    srcs = case.sources
    names = tuple(src["kind"] for src in srcs)
    is_slack = np.array([kinds.SOURCE_KINDS[k].fixes_angle for k in names], dtype=bool)
    is_pq = np.array([not kinds.SOURCE_KINDS[k].fixes_v for k in names], dtype=bool)
    v_src, angle_deg, p_src, q_src, q_min, q_max = _columns(
        srcs, "v_pu", "angle_deg", "p_kw", "q_kvar", "q_min_kvar", "q_max_kvar"
    ).T
    return Sources(
        ids=tuple(src["id"] for src in srcs),
        node=np.array([index[src["bus"]] for src in srcs], dtype=np.int64),
        kind=names,
        p_pu=p_src * kw,
        q_pu=q_src * kw,
        v_pu=np.where(is_pq, math.nan, _given(v_src, 1.0)),
        angle_rad=np.where(is_slack, np.radians(_given(angle_deg)), math.nan),
        q_min_pu=q_min * kw,
        q_max_pu=q_max * kw,
    )


def _voltage_controllers(case: Case) -> list[Mapping[str, Any]]:
    secondary = case.secondary
    return list(secondary.get("voltage") or []) if secondary else []


def _units(case: Case, nodes: _Nodes, kw: float) -> Units:
    dgs, index = case.dgs, nodes.index
    driver = {dg_id: k for k, c in enumerate(_voltage_controllers(case)) for dg_id in c["dgs"]}
    kp, kq, v_set, p_set, q_set, s_max = _columns(dgs, "kp", "kq", "v_set_pu", "p_set_kw", "q_set_kvar", "s_max_kva").T
    return Units(
        ids=tuple(dg["id"] for dg in dgs),
        node=np.array([index[control_node(dg)] for dg in dgs], dtype=np.int64),
        control=np.array([kinds.UNIT_KINDS[dg["control"]].code for dg in dgs], dtype=np.int64),
        kp_rad_s_w=kp,
        kq_v_var=kq,
        v_set_pu=v_set,
        p_set_pu=p_set * kw,
        q_set_pu=q_set * kw,
        s_max_pu=s_max * kw,
        v_base_v=nodes.bus_v_kv[np.array([index[dg["bus"]] for dg in dgs], dtype=np.int64)] * 1e3,
        controller=np.array([driver.get(dg["id"], -1) for dg in dgs], dtype=np.int64),
    )


def _secondary(case: Case, index: dict[str, int]) -> Secondary | None:
    if not case.secondary:
        return None
    freq = case.secondary["frequency"]
    controllers = _voltage_controllers(case)
    return Secondary(
        node=index[freq["bus"]],
        ki=float(freq["ki"]),
        angle0_rad=math.radians(freq["angle0_deg"]),
        restore_node=np.array([index[c["bus"]] for c in controllers], dtype=np.int64),
        v_ref_pu=np.array([c["v_ref_pu"] for c in controllers], dtype=float),
        restore_ids=tuple(c["bus"] for c in controllers),
    )


def compile_network(case: Case) -> Network:
    """The case as per-unit arrays: nodes (the buses, then each unit's filter-capacitor
    node behind its feeder), branches (lines, then feeders) with their impedances at f*,
    loads, sources, units with their droop settings, and the secondary control. Every
    formulation (Newton, EOPF, time domain) starts from this; a network of several
    islands is refused here (``mgflow.pf.islands`` splits it for the power flow)."""
    one_network(case.islands, case.source, "this study")
    s_base_va = float(case.base["s_kva"]) * 1e3
    kw = 1e3 / s_base_va  # p.u. per kW
    nodes = _nodes(case, s_base_va)
    bus_cols = _columns(case.buses, "gs_kw", "bs_kvar", "vmin_pu", "vmax_pu", "v_start_pu", "angle_start_deg")
    shunts = _given(bus_cols[:, 0:2]) * kw
    branches, impedance_loads = _branches_and_impedance_loads(case, nodes, kw)
    power_loads = _power_loads(case, nodes.index, kw)
    internal = len(nodes.ids) - nodes.n_bus

    def per_node(values: FloatArray, internal_value: float) -> FloatArray:
        return np.concatenate([values, np.full(internal, internal_value)])

    position = {load["id"]: i for i, load in enumerate(case.loads)}
    return Network(
        case=case,
        node_ids=tuple(nodes.ids),
        n_bus=nodes.n_bus,
        s_base_va=s_base_va,
        omega_nom_rad_s=case.omega_nom_rad_s,
        node_v_base_kv=nodes.v_kv,
        g_shunt_pu=per_node(shunts[:, 0], 0.0),
        b_shunt_pu=per_node(shunts[:, 1], 0.0),
        branches=branches,
        power_loads=power_loads,
        impedance_loads=impedance_loads,
        sources=_sources(case, nodes.index, kw),
        units=_units(case, nodes, kw),
        secondary=_secondary(case, nodes.index),
        vmin_pu=per_node(bus_cols[:, 2], math.nan),
        vmax_pu=per_node(bus_cols[:, 3], math.nan),
        start_v_pu=per_node(bus_cols[:, 4], math.nan),
        start_angle_rad=np.radians(per_node(bus_cols[:, 5], math.nan)),
        load_order=np.argsort([position[load_id] for load_id in power_loads.ids + impedance_loads.ids], kind="stable"),
    )


@dataclass(frozen=True)
class BranchAdmittances:
    """The four entries of each branch's two-port admittance, and their d/dnu."""

    yff: ComplexArray
    yft: ComplexArray
    ytf: ComplexArray
    ytt: ComplexArray


def refuse_distributed(net: Network, study: str) -> None:
    """A study whose model takes lumped lines (the time domain, the EOPF) names the first
    distributed line instead of approximating it silently."""
    br = net.branches
    if br.distributed.any():
        line = br.ids[int(np.flatnonzero(br.distributed)[0])]
        raise CaseError(
            f"{study} takes lumped lines; {line} is model: distributed (solve, sweep and the passive scan take "
            "it exactly): give it model: pi with its totals r_ohm, l_mh, c_uf",
            net.case.source,
            "lines",
            line,
            "model",
        )


def branch_parts(br: Branches, nu: Any) -> elements.BranchParts:
    """Every branch's two-port at nu (a number or a column of frequencies): MATPOWER's
    branch (``elements.branch_two_port``), the exact one for the distributed lines."""
    parts = elements.branch_two_port(br.r_pu, br.x_pu, br.b_pu, br.tap.real, br.tap.imag, nu)
    if not br.distributed.any():
        return parts
    k = br.distributed
    exact = elements.distributed_two_port(br.r_pu[k], br.x_pu[k], br.b_pu[k], br.tap.real[k], br.tap.imag[k], nu)
    return elements.BranchParts(
        *(
            (_merged(lumped_re, k, line_re), _merged(lumped_im, k, line_im))
            for (lumped_re, lumped_im), (line_re, line_im) in zip(parts, exact, strict=True)
        )
    )


def _merged(lumped: Any, k: NDArray[np.bool_], exact: Any) -> FloatArray:
    """The lumped values with the branches k (the last axis) replaced by ``exact``."""
    shape = np.broadcast_shapes(np.shape(lumped), (*np.shape(exact)[:-1], len(k)))
    out = np.array(np.broadcast_to(lumped, shape), dtype=float)
    out[..., k] = exact
    return out


def branch_admittances(br: Branches, nu: float) -> tuple[BranchAdmittances, BranchAdmittances]:
    """Every branch's two-port at nu (``branch_parts``) and its derivative in nu (the
    Newton Jacobian's, written by hand)."""
    value = BranchAdmittances(*(re + 1j * im for re, im in branch_parts(br, nu)))
    g_s, b_s = elements.series_admittance(br.r_pu, br.x_pu, nu)
    dys = -1j * br.x_pu * (g_s + 1j * b_s) ** 2  # d/dnu of 1 / (r + j nu x)
    dytt = dys + 0.5j * br.b_pu
    if br.distributed.any():
        k = br.distributed
        line = elements.uniform_line(br.r_pu[k], br.x_pu[k], br.b_pu[k], nu)
        dys[k] = -line.dz_series / line.z_series**2
        dytt[k] = dys[k] + line.dy_half
    deriv = BranchAdmittances(dytt / np.abs(br.tap) ** 2, -dys / br.tap.conj(), -dys / br.tap, dytt)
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
        # The pattern, in the order of Y.data, for formulations that work entry by entry.
        self.pattern_rows: IntArray = (unique // n).astype(np.int64)
        self.pattern_cols: IntArray = (unique % n).astype(np.int64)
        self.diagonal_slot: IntArray = np.searchsorted(unique, nodes * n + nodes).astype(np.int64)
        counts = np.bincount(unique // n, minlength=n)
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self._net = net
        self._il_node = il.node
        self._matrices: dict[bool, sp.csr_matrix] = {}
        self._filled_at: dict[bool, float] = {}
        self.impedance_scale: FloatArray = np.ones(len(net.impedance_loads.ids))

    def scale_impedance_loads(self, factor: FloatArray) -> None:
        """Multiply each impedance load's admittance (its power at a given voltage)."""
        self.impedance_scale = np.asarray(factor, dtype=float)
        self._filled_at.clear()

    def impedance_load_admittance(self, nu: float) -> ComplexArray:
        """The admittance of each impedance load at nu, in p.u."""
        il = self._net.impedance_loads
        g, b = elements.series_admittance(il.r_pu, il.x_pu, nu)
        return np.asarray(self.impedance_scale * (g + 1j * b))

    def _shunt(self, nu: float, derivative: bool) -> ComplexArray:
        """Bus shunts and impedance loads at each node, or their d/dnu."""
        net = self._net
        il = net.impedance_loads
        if derivative:
            d_load = -1j * il.x_pu * self.impedance_scale / (il.r_pu + 1j * nu * il.x_pu) ** 2
            d_shunt = elements.shunt_admittance_derivative(net.b_shunt_pu, nu)
            return np.asarray(1j * d_shunt + accumulate(il.node, d_load, self._n))
        g, b = elements.shunt_admittance(net.g_shunt_pu, net.b_shunt_pu, nu)
        return np.asarray(g + 1j * b + accumulate(il.node, self.impedance_load_admittance(nu), self._n))

    def _at(self, nu: float, derivative: bool) -> sp.csr_matrix:
        # One matrix object each for Y and dY/dnu, refilled when the frequency changes:
        # building a scipy matrix costs more than a small network's whole iteration.
        if derivative not in self._matrices:
            self._matrices[derivative] = sp.csr_matrix(
                (np.zeros(self._nnz, dtype=complex), self._indices, self._indptr), shape=(self._n, self._n)
            )
        matrix = self._matrices[derivative]
        if self._filled_at.get(derivative) != nu:
            value, deriv = branch_admittances(self._net.branches, nu)
            parts = deriv if derivative else value
            values = np.concatenate([parts.yff, parts.yft, parts.ytf, parts.ytt, self._shunt(nu, derivative)])
            matrix.data[:] = np.bincount(self._slot, weights=values.real, minlength=self._nnz)
            matrix.data += 1j * np.bincount(self._slot, weights=values.imag, minlength=self._nnz)
            self._filled_at[derivative] = nu
        return matrix

    def at(self, nu: float) -> sp.csr_matrix:
        """Y at nu = omega / omega*; valid until Y is asked for at another frequency."""
        return self._at(nu, derivative=False)

    def derivative_at(self, nu: float) -> sp.csr_matrix:
        """dY/dnu at nu; valid until it is asked for at another frequency."""
        return self._at(nu, derivative=True)


def accumulate(index: IntArray, values: ComplexArray, n: int) -> ComplexArray:
    return np.bincount(index, weights=values.real, minlength=n) + 1j * np.bincount(
        index, weights=values.imag, minlength=n
    )
