"""Compile a Case into per-unit arrays and index maps, and the admittance matrix Y(omega),
assembled from the element laws (``Assembler``: the power flow's Y and dY/dnu at one nu,
the scan's Y at a batch of frequencies).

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
from mgflow.kinds import impedance_load, line_models, shunt

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
# numpy's stubs lose complex dtypes through arithmetic (1 / z is "float64" to mypy).
ComplexArray = NDArray[Any]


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
    model: IntArray  # the line model's code (``mgflow.kinds.line_models``); distributed: r, x, b are totals

    @cached_property
    def line_data(self) -> line_models.LineData:
        return line_models.LineData(self.r_pu, self.x_pu, self.b_pu, self.tap.real, self.tap.imag)

    @cached_property
    def model_groups(self) -> list[tuple[line_models.LineModel, IntArray]]:
        """(model, its branches) for each law present, the branches of one law together."""
        return line_models.groups(self.model)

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
        model=np.array(
            [line_models.model_code(line.get("model"), b) for line, b in zip(lines, line_imp[2], strict=True)]
            + [line_models.PI] * n_feeder,
            dtype=np.int64,
        ),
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
    """The four entries of each branch's two-port admittance, or their d/dnu."""

    yff: ComplexArray
    yft: ComplexArray
    ytf: ComplexArray
    ytt: ComplexArray


def refuse_unsupported(net: Network, study: str) -> None:
    """A study names the first branch whose line model it does not take (the table in
    ``mgflow.kinds.line_models``), or the first unit or source whose kind it does not take
    (``mgflow.kinds.refuse_kinds``), instead of approximating it silently."""
    kinds.refuse_kinds(net, study)
    br = net.branches
    found = line_models.unsupported(br.model, study)
    if found is None:
        return
    k, model = found
    takers = [name for name in line_models.ALL_STUDIES if name in model.studies]
    raise CaseError(
        f"{study} takes lumped lines; {br.ids[k]} is model: {model.name} (which {', '.join(sorted(takers))} take "
        "exactly): give it model: pi with its totals r_ohm, l_mh, c_uf",
        net.case.source,
        "lines",
        br.ids[k],
        "model",
    )


def branch_parts(br: Branches, nu: Any, derivative: bool = False) -> elements.BranchParts:
    """Every branch's two-port at nu (a number or a column of frequencies), or its d/dnu,
    each by its line model (``mgflow.kinds.line_models``)."""
    groups = br.model_groups
    if len(groups) == 1:
        model, _ = groups[0]
        return model.two_port_dw(br.line_data, nu) if derivative else model.two_port(br.line_data, nu)
    parts: list[elements.Pair] = [(0.0, 0.0)] * 4
    for model, k in groups:
        line = line_models.LineData(*(np.asarray(column)[k] for column in br.line_data))
        own = model.two_port_dw(line, nu) if derivative else model.two_port(line, nu)
        parts = [(_merged(re, k, own_re, len(br.ids)), _merged(im, k, own_im, len(br.ids)))
                 for (re, im), (own_re, own_im) in zip(parts, own, strict=True)]  # fmt: skip
    return elements.BranchParts(*parts)


def _merged(values: Any, k: IntArray, own: Any, n_branch: int) -> FloatArray:
    """``values`` (broadcast to the branches, the last axis) with the branches k set to ``own``."""
    shape = np.broadcast_shapes(np.shape(values), (*np.shape(own)[:-1], n_branch))
    out = np.array(np.broadcast_to(values, shape), dtype=float)
    out[..., k] = own
    return out


def branch_values(br: Branches, nu: Any, derivative: bool = False) -> BranchAdmittances:
    """``branch_parts`` as complex arrays."""
    return BranchAdmittances(*(np.asarray(re) + 1j * np.asarray(im) for re, im in branch_parts(br, nu, derivative)))


@dataclass(frozen=True)
class SparsePattern:
    """An admittance matrix's pattern (CSR, or CSC where column-major) over the kept nodes,
    and where each element entry (``Assembler.entries``) adds into its data."""

    indices: NDArray[np.int32]
    indptr: NDArray[np.int32]
    n: int
    linear: IntArray  # each stored entry's major * n + minor position
    kept: IntArray  # the entries between kept nodes
    slot: IntArray  # each kept entry's place in the data
    n_entries: int

    @cached_property
    def assembly(self) -> sp.csr_matrix:
        """(data, entries): the data as one sparse product of the entries, for a batch."""
        ones = np.ones(len(self.kept))
        return sp.csr_matrix((ones, (self.slot, self.kept)), shape=(len(self.linear), self.n_entries))

    def fill(self, values: ComplexArray) -> tuple[FloatArray, FloatArray]:
        """(real, imaginary) data of one matrix from its entries' values."""
        if len(self.kept) != self.n_entries:
            values = values[self.kept]
        n = len(self.linear)
        re = np.bincount(self.slot, weights=values.real, minlength=n)
        im = np.bincount(self.slot, weights=values.imag, minlength=n)
        return re.astype(float, copy=False), im.astype(float, copy=False)


class Assembler:
    """The admittance matrix from the element laws, for the power flow (Y and dY/dnu at one
    nu, ``Admittance``) and the scan (Y at a batch of frequencies, ``mgflow.scan.network``):
    its entries are every branch's two-port by its line model (``mgflow.kinds.line_models``),
    then each node's elements to ground, the bus shunt (``mgflow.kinds.shunt``) and the
    impedance loads (``mgflow.kinds.impedance_load``); ``pattern`` says where each adds."""

    def __init__(self, net: Network) -> None:
        self.net = net
        br, n = net.branches, net.n_node
        nodes = np.arange(n)
        self.rows: IntArray = np.concatenate([br.f, br.f, br.t, br.t, nodes])
        self.cols: IntArray = np.concatenate([br.f, br.t, br.f, br.t, nodes])

    @cached_property
    def load_scatter(self) -> sp.csr_matrix:
        """(impedance loads, nodes): each load adds to its node (for a batch of frequencies)."""
        return scatter(self.net.impedance_loads.node, self.net.n_node)

    def branches(self, nu: Any, derivative: bool = False) -> BranchAdmittances:
        return branch_values(self.net.branches, nu, derivative)

    def impedance_loads(self, nu: Any, derivative: bool = False) -> ComplexArray:
        """Each impedance load's admittance at nu (a number or a column), or its d/dnu."""
        il = self.net.impedance_loads
        law = impedance_load.admittance_derivative if derivative else impedance_load.admittance
        g, b = law(il.r_pu, il.x_pu, nu)
        return np.asarray(g + 1j * b)

    def nodes(self, nu: Any, derivative: bool = False, impedance_scale: FloatArray | None = None) -> ComplexArray:
        """(nodes,) at a number nu, or (frequencies, nodes) at a column: every element to
        ground at each node (the bus shunt, the impedance loads times their scale), or d/dnu."""
        net = self.net
        if derivative:
            g, b = shunt.admittance_derivative(net.b_shunt_pu, nu)
        else:
            g, b = shunt.admittance(net.g_shunt_pu, net.b_shunt_pu, nu)
        y_load = self.impedance_loads(nu, derivative)
        if impedance_scale is not None:
            y_load = impedance_scale * y_load
        if np.ndim(nu) == 0:
            return np.asarray(g + 1j * b + accumulate(net.impedance_loads.node, y_load, net.n_node))
        total: ComplexArray = np.asarray(g + 1j * b, dtype=complex) * np.ones((len(nu), net.n_node))
        if len(net.impedance_loads.ids):
            total += y_load @ self.load_scatter
        return total

    def entries(self, nu: float, derivative: bool = False, impedance_scale: FloatArray | None = None) -> ComplexArray:
        """Every entry's value at one nu, in the order of ``rows`` and ``cols``."""
        parts = self.branches(nu, derivative)
        return np.concatenate([parts.yff, parts.yft, parts.ytf, parts.ytt, self.nodes(nu, derivative, impedance_scale)])

    def pattern(self, position: IntArray | None = None, column_major: bool = False) -> SparsePattern:
        """The pattern between the nodes with a ``position`` (>= 0: its row and column), all
        nodes in their order where None."""
        position = np.arange(self.net.n_node) if position is None else position
        m = int(np.count_nonzero(position >= 0))
        rows, cols = (self.cols, self.rows) if column_major else (self.rows, self.cols)
        kept = np.flatnonzero((position[rows] >= 0) & (position[cols] >= 0))
        linear = position[rows[kept]] * m + position[cols[kept]]
        unique, slot = np.unique(linear, return_inverse=True)
        counts = np.bincount(unique // m, minlength=m)
        return SparsePattern(
            indices=(unique % m).astype(np.int32),
            indptr=np.concatenate([[0], np.cumsum(counts)]).astype(np.int32),
            n=m,
            linear=unique,
            kept=kept,
            slot=slot,
            n_entries=len(rows),
        )


class Admittance:
    """Y(nu) and dY/dnu on a fixed sparsity pattern, refilled in O(nnz) per frequency."""

    def __init__(self, net: Network) -> None:
        self.assembler = Assembler(net)
        pattern = self.assembler.pattern()
        n = net.n_node
        self._pattern = pattern
        # The pattern, in the order of Y.data, for formulations that work entry by entry.
        self.pattern_rows: IntArray = (pattern.linear // n).astype(np.int64)
        self.pattern_cols: IntArray = (pattern.linear % n).astype(np.int64)
        nodes = np.arange(n)
        self.diagonal_slot: IntArray = np.searchsorted(pattern.linear, nodes * n + nodes).astype(np.int64)
        self._n = n
        self._matrices: dict[bool, sp.csr_matrix] = {}
        self._filled_at: dict[bool, float] = {}
        self.impedance_scale: FloatArray = np.ones(len(net.impedance_loads.ids))

    def scale_impedance_loads(self, factor: FloatArray) -> None:
        """Multiply each impedance load's admittance (its power at a given voltage)."""
        self.impedance_scale = np.asarray(factor, dtype=float)
        self._filled_at.clear()

    def impedance_load_admittance(self, nu: float) -> ComplexArray:
        """The admittance of each impedance load at nu, in p.u."""
        return np.asarray(self.impedance_scale * self.assembler.impedance_loads(nu))

    def _at(self, nu: float, derivative: bool) -> sp.csr_matrix:
        # One matrix object each for Y and dY/dnu, refilled when the frequency changes:
        # building a scipy matrix costs more than a small network's whole iteration.
        pattern = self._pattern
        if derivative not in self._matrices:
            self._matrices[derivative] = sp.csr_matrix(
                (np.zeros(len(pattern.linear), dtype=complex), pattern.indices, pattern.indptr),
                shape=(self._n, self._n),
            )
        matrix = self._matrices[derivative]
        if self._filled_at.get(derivative) != nu:
            re, im = pattern.fill(self.assembler.entries(nu, derivative, self.impedance_scale))
            matrix.data[:] = re
            matrix.data += 1j * im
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


def scatter(node: IntArray, n: int) -> sp.csr_matrix:
    """(elements, nodes): element k adds to node[k]."""
    return sp.csr_matrix((np.ones(len(node)), (np.arange(len(node)), node)), shape=(len(node), n))
