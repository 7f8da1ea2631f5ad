"""The extended optimal power flow (thesis ch. 3, eq. 3.1-3.8) as one CasADi NLP per case.

Decisions: kp, kq and v_set of every droop unit (kp and kq scaled by a reference so that
IPOPT sees numbers near one). State: node angles and magnitudes and, in an island, the
frequency deviation. Equality constraints: the droop power flow, with the device laws of
``mgflow.devices`` (the same functions the Newton power flow evaluates), branch flows
with reactances that follow the frequency, and P_out = eta(P_in) P_in (eq. 3.3) with the
input power P_in of each unit with an efficiency curve as a variable. Inequalities:
S_n^2 <= S_max^2. Bounds: the decision box, bus voltage limits, the frequency band.

Loads (p_kw, q_kvar of every power load) and capacities (s_max_kva of every unit) are
parameters, so a profile re-solves one NLP with warm starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from mgflow import devices, elements, kinds
from mgflow.case.model import Case
from mgflow.errors import CaseError
from mgflow.kinds import impedance_load, line_models, shunt
from mgflow.kinds.unit_base import q_law
from mgflow.network import Branches, FloatArray, IntArray, Network, compile_network, refuse_unsupported

# What the NLP takes as parameters; a profile that sets anything else rebuilds it per step.
PARAMETERS = {("loads", "p_kw"), ("loads", "q_kvar"), ("dgs", "s_max_kva")}
NO_LIMIT_PU = 1e6  # a capacity that never binds, for units without s_max_kva
MAX_STABILITY_CUTS = 8
_IPOPT_OPTIONS: dict[str, Any] = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": 0,
    "ipopt.tol": 1e-10,
    "ipopt.constr_viol_tol": 1e-10,
    "ipopt.max_iter": 500,
    "ipopt.linear_solver": "mumps",
}
_WARM_OPTIONS: dict[str, Any] = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
    "ipopt.mu_init": 1e-6,
}


@dataclass(frozen=True)
class NlpLayout:
    """Where each group of variables sits in x."""

    theta: IntArray  # nodes with a free angle
    vm: IntArray  # nodes with a free magnitude
    has_dw: bool
    n_droop: int
    n_eff: int

    def slices(self) -> dict[str, slice]:
        sizes = [
            ("theta", len(self.theta)),
            ("vm", len(self.vm)),
            ("dw", int(self.has_dw)),
            ("kp", self.n_droop),
            ("kq", self.n_droop),
            ("v_set", self.n_droop),
            ("p_in", self.n_eff),
        ]
        out, pos = {}, 0
        for name, size in sizes:
            out[name] = slice(pos, pos + size)
            pos += size
        return out


@dataclass
class OpfProblem:
    case: Case
    net: Network
    layout: NlpLayout
    slices: dict[str, slice]
    nlp: dict[str, Any]
    solver: Any  # casadi.Function (cold start)
    lbx: FloatArray
    ubx: FloatArray
    lbg: FloatArray
    ubg: FloatArray
    kp_ref: FloatArray
    kq_ref: FloatArray
    eff_units: IntArray  # unit index of each P_in variable
    eff_coeffs: FloatArray  # (n_eff, 4): a1, a0, b1, b0
    v_ref_pu: float
    weights: tuple[float, float]
    g_labels: list[str]
    outputs: Any  # casadi.Function x, p -> (vm, theta, nu, p_unit, q_unit, f_eta, f_v)
    n_pl: int
    n_cuts: int  # slots for linear stability cuts a . d <= b on the decisions d (opf.min_damping_per_s)

    _warm: Any = None

    @property
    def warm_solver(self) -> Any:
        """The same NLP with IPOPT's warm-start options, made on first use."""
        if self._warm is None:
            self._warm = ca.nlpsol("eopf_warm", "ipopt", self.nlp, {**_IPOPT_OPTIONS, **_WARM_OPTIONS})
        return self._warm

    @property
    def decision_slice(self) -> slice:
        """kp, kq and v_set (scaled) are contiguous in x."""
        return slice(self.slices["kp"].start, self.slices["v_set"].stop)

    def parameters(self, net: Network, cuts: FloatArray | None = None) -> FloatArray:
        """p for the loads and capacities of ``net`` (a network of the same case) and the
        stability cuts, rows (a, b) of a . d <= b; unused slots hold 0 . d <= 1."""
        s_max = np.where(np.isnan(net.units.s_max_pu), NO_LIMIT_PU, net.units.s_max_pu)
        n_dec = self.decision_slice.stop - self.decision_slice.start
        slots = np.zeros((self.n_cuts, n_dec + 1))
        slots[:, -1] = 1.0
        if cuts is not None and len(cuts):
            slots[: len(cuts)] = cuts
        return np.concatenate([net.power_loads.p_pu, net.power_loads.q_pu, s_max, slots.ravel()])


def decision_box(case: Case, key: str, nominal: FloatArray) -> tuple[FloatArray, FloatArray]:
    """opf.bounds[key] when given; else kp and kq within a factor 10 of the case's value
    and v_set_pu in [0.9, 1.1]."""
    given = ((case.opf or {}).get("bounds") or {}).get(key)
    if given is not None:
        return np.full(len(nominal), given[0]), np.full(len(nominal), given[1])
    if key == "v_set_pu":
        return np.full(len(nominal), 0.9), np.full(len(nominal), 1.1)
    return nominal / 10.0, nominal * 10.0


def _check_supported(case: Case, net: Network) -> None:
    refuse_unsupported(net, line_models.EOPF)  # the unit kinds too: the EOPF takes droop units only
    if not len(net.units.ids):
        raise CaseError("the EOPF needs at least one droop unit", case.source, "dgs")
    opf = case.opf or {}
    nodes = set(net.node_ids[: net.n_bus])
    for bus in opf.get("pcc") or []:
        if bus not in nodes:
            raise CaseError(f"unknown bus {bus!r}", case.source, "opf", None, "pcc")


@dataclass(frozen=True)
class _Variables:
    """The NLP's symbols: x (angles, magnitudes, the frequency deviation of an island, the
    scaled decisions, the units' input powers) and p (loads, capacities, stability cuts),
    and the network quantities they make."""

    layout: NlpLayout
    slices: dict[str, slice]
    x: Any
    p: Any
    theta: Any
    vm: Any
    nu: Any
    kp: Any
    kq: Any
    v_set: Any
    kp_ref: FloatArray
    kq_ref: FloatArray
    eff_units: IntArray
    eff_coeffs: FloatArray  # (n_eff, 4): a1, a0, b1, b0
    n_pl: int
    n_cuts: int


def _variables(case: Case, net: Network) -> _Variables:
    roles, units, dgs = net.roles, net.units, case.dgs  # the power flow's fixed and free quantities
    island = roles.reference is not None
    eff_units = np.array([k for k, dg in enumerate(dgs) if dg.get("efficiency")], dtype=np.int64)
    eff_coeffs = np.array(
        [[dgs[k]["efficiency"][c] for c in ("a1", "a0", "b1", "b0")] for k in eff_units], dtype=float
    ).reshape(-1, 4)
    n_droop = len(units.ids)
    layout = NlpLayout(
        np.flatnonzero(roles.free_angle), np.flatnonzero(~roles.fixed_v), island, n_droop, len(eff_units)
    )
    sl = layout.slices()
    x = ca.SX.sym("x", sl["p_in"].stop)
    n_pl = len(net.power_loads.ids)
    n_cuts = MAX_STABILITY_CUTS if case.opf_settings.get("min_damping_per_s") is not None else 0
    p = ca.SX.sym("p", 2 * n_pl + n_droop + n_cuts * (3 * n_droop + 1))
    # Node voltages: fixed where a source fixes them.
    theta = ca.SX(roles.theta_rad)
    vm = ca.SX(roles.vm_pu)
    for k, node in enumerate(layout.theta):
        theta[int(node)] = x[sl["theta"].start + k]
    for k, node in enumerate(layout.vm):
        vm[int(node)] = x[sl["vm"].start + k]
    nu = 1.0 + x[sl["dw"].start] / net.omega_nom_rad_s if island else ca.SX(1.0)
    # Scale kp and kq by the geometric middle of their box, so IPOPT sees numbers near 1.
    kp_ref = np.sqrt(np.prod(decision_box(case, "kp", units.kp_rad_s_w), axis=0))
    kq_ref = np.sqrt(np.prod(decision_box(case, "kq", units.kq_v_var), axis=0))
    return _Variables(
        layout=layout,
        slices=sl,
        x=x,
        p=p,
        theta=theta,
        vm=vm,
        nu=nu,
        kp=x[sl["kp"]] * ca.DM(kp_ref),
        kq=x[sl["kq"]] * ca.DM(kq_ref),
        v_set=x[sl["v_set"]],
        kp_ref=kp_ref,
        kq_ref=kq_ref,
        eff_units=eff_units,
        eff_coeffs=eff_coeffs,
        n_pl=n_pl,
        n_cuts=n_cuts,
    )


def _unit_powers(net: Network, v: _Variables) -> tuple[Any, Any]:
    """Each droop unit's P and Q (p.u.) by the laws of its kind (``mgflow.kinds.droop``; the
    EOPF takes droop units only)."""
    units = net.units
    droop = kinds.UNIT_KINDS["droop"]
    g_f = droop.gain(v.kp, net.omega_nom_rad_s, 0.0, net.s_base_va)
    g_q = devices.voltage_gain_pu(v.kq, ca.DM(units.v_base_v), net.s_base_va)
    p_unit = droop.p_law(v.nu, 1.0, ca.DM(units.p_set_pu), g_f)
    q_unit = q_law(v.vm[units.node.tolist()], v.v_set, 0.0, ca.DM(units.q_set_pu), g_q)
    return p_unit, q_unit


def _balance(net: Network, v: _Variables, p_unit: Any, q_unit: Any) -> tuple[Any, Any]:
    """The P and Q mismatch at every node: what flows into the network and the loads less
    what the units and the fixed sources inject."""
    n, src, pl, units = net.n_node, net.sources, net.power_loads, net.units
    p_net, q_net = _network_injections(net, v.vm, v.theta, v.nu)
    p_load, q_load = kinds.load_powers(
        pl, v.vm[pl.node.tolist()], v.nu, v.p[: v.n_pl], v.p[v.n_pl : 2 * v.n_pl], ca.DM, ca.vertcat
    )
    fixed_p, fixed_q = kinds.source_injections(src)
    to_pl, to_units, to_src = _incidence(pl.node, n), _incidence(units.node, n), _incidence(src.node, n)
    p_mis = p_net + ca.mtimes(to_pl, p_load) - ca.mtimes(to_units, p_unit) - ca.mtimes(to_src, ca.DM(fixed_p))
    q_mis = q_net + ca.mtimes(to_pl, q_load) - ca.mtimes(to_units, q_unit) - ca.mtimes(to_src, ca.DM(fixed_q))
    return p_mis, q_mis


def _constraints(
    net: Network, v: _Variables, p_unit: Any, q_unit: Any, p_out_kw: Any
) -> tuple[Any, list[str], FloatArray, FloatArray]:
    """(g, labels, lbg, ubg): the power balance where the power flow writes it, eq. 3.3 per
    unit with a curve, S <= S_max, and the stability cuts (slots, filled as parameters)."""
    roles, units = net.roles, net.units
    n_droop, n_dec = len(units.ids), 3 * len(units.ids)
    p_mis, q_mis = _balance(net, v, p_unit, q_unit)
    p_rows, q_rows = np.flatnonzero(~roles.slack), np.flatnonzero(~roles.fixed_v)
    p_in = v.x[v.slices["p_in"]]
    eff_residual = [
        devices.efficiency_residual(p_in[k], p_out_kw[k], *v.eff_coeffs[k]) for k in range(len(v.eff_units))
    ]
    s_max = v.p[2 * v.n_pl : 2 * v.n_pl + n_droop]
    capacity = p_unit**2 + q_unit**2 - s_max**2
    decisions = v.x[v.slices["kp"].start : v.slices["v_set"].stop]
    n_cuts = v.n_cuts
    cut_rows = ca.reshape(v.p[2 * v.n_pl + n_droop :], n_dec + 1, n_cuts).T if n_cuts else ca.SX(0, n_dec + 1)
    cuts = ca.mtimes(cut_rows[:, :n_dec], decisions) - cut_rows[:, n_dec] if n_cuts else ca.SX(0, 1)
    g = ca.vertcat(p_mis[p_rows.tolist()], q_mis[q_rows.tolist()], *eff_residual, capacity, cuts)
    labels = (
        [f"P balance at {net.node_ids[i]}" for i in p_rows]
        + [f"Q balance at {net.node_ids[i]}" for i in q_rows]
        + [f"efficiency curve of {units.ids[k]}" for k in v.eff_units]
        + [f"capacity of {u}" for u in units.ids]
        + [f"stability cut {k + 1}" for k in range(n_cuts)]
    )
    n_eq = len(p_rows) + len(q_rows) + len(v.eff_units)
    lbg = np.concatenate([np.zeros(n_eq), np.full(n_droop + n_cuts, -np.inf)])
    return g, labels, lbg, np.zeros(n_eq + n_droop + n_cuts)


def _objective(case: Case, net: Network, v: _Variables, p_out_kw: Any) -> tuple[Any, Any, Any]:
    """Eq. 3.8: alpha sum (P_in - P_out)^2 [kW^2] + beta sum_pcc (|V| - v_ref)^2, as
    (objective, F_eta, F_V)."""
    opf = case.opf_settings
    alpha, beta = float(opf["weights"]["efficiency"]), float(opf["weights"]["voltage"])
    pcc_nodes = np.array([net.node_ids.index(b) for b in opf["pcc"]], dtype=np.int64)
    p_in = v.x[v.slices["p_in"]]
    f_eta = ca.sumsqr(p_in - p_out_kw) if len(v.eff_units) else ca.SX(0.0)
    f_v = ca.sumsqr(v.vm[pcc_nodes.tolist()] - float(opf["v_ref_pu"]))
    return alpha * f_eta + beta * f_v, f_eta, f_v


def build(case: Case) -> OpfProblem:
    """Build the NLP of ``case`` once (variables, constraints, objective, IPOPT); solve it
    with ``mgflow.opf.optimize``."""
    net = compile_network(case)
    _check_supported(case, net)
    v = _variables(case, net)
    p_unit, q_unit = _unit_powers(net, v)
    kw = net.s_base_va / 1e3
    p_out_kw = p_unit[v.eff_units.tolist()] * kw if len(v.eff_units) else ca.SX(0, 1)
    g, labels, lbg, ubg = _constraints(net, v, p_unit, q_unit, p_out_kw)
    objective, f_eta, f_v = _objective(case, net, v, p_out_kw)
    opf = case.opf_settings
    lbx, ubx = _variable_bounds(case, net, v.layout, v.slices, v.kp_ref, v.kq_ref, v.slices["p_in"].stop)
    nlp = {"x": v.x, "p": v.p, "f": objective, "g": g}
    return OpfProblem(
        case=case,
        net=net,
        layout=v.layout,
        slices=v.slices,
        nlp=nlp,
        solver=ca.nlpsol("eopf", "ipopt", nlp, _IPOPT_OPTIONS),
        lbx=lbx,
        ubx=ubx,
        lbg=lbg,
        ubg=ubg,
        kp_ref=v.kp_ref,
        kq_ref=v.kq_ref,
        eff_units=v.eff_units,
        eff_coeffs=v.eff_coeffs,
        v_ref_pu=float(opf["v_ref_pu"]),
        weights=(float(opf["weights"]["efficiency"]), float(opf["weights"]["voltage"])),
        g_labels=labels,
        outputs=ca.Function("outputs", [v.x, v.p], [v.vm, v.theta, v.nu, p_unit, q_unit, f_eta, f_v]),
        n_pl=v.n_pl,
        n_cuts=v.n_cuts,
    )


def _incidence(nodes: IntArray, n: int) -> ca.DM:
    """Sparse n x len(nodes) matrix that sums element values into their nodes."""
    m = len(nodes)
    return ca.DM.triplet(nodes.tolist(), list(range(m)), ca.DM.ones(m), n, m) if m else ca.DM(n, 0)


def _pick(vector: Any, index: list[int]) -> Any:
    """``vector[index]`` as a column; CasADi makes a 1x0 row of a 1x1 indexed by []."""
    return vector[index] if index else ca.SX(0, 1)


def _column(values: Any) -> Any:
    """A column vector, also when empty (a network without branches or impedance loads):
    CasADi reads an empty array as 1x0, which no column can be multiplied with."""
    return ca.DM(np.asarray(values, dtype=float).reshape(-1, 1))


def _network_injections(net: Network, vm: Any, theta: Any, nu: Any) -> tuple[Any, Any]:
    """P and Q flowing from each node into the network (branches, shunts, impedance loads)
    by the element laws (``mgflow.kinds``: line models, shunt, impedance load), in real arithmetic:
    S_f = conj(y_ff) V_f^2 + conj(y_ft) V_f V_t e^{j(theta_f - theta_t)}."""
    br = net.branches
    n = net.n_node
    (g_ff, b_ff), (g_ft, b_ft), (g_tf, b_tf), (g_tt, b_tt) = _two_ports(br, nu)
    f, t = br.f.tolist(), br.t.tolist()
    vf, vt = _pick(vm, f), _pick(vm, t)
    dth = _pick(theta, f) - _pick(theta, t)
    cos_d, sin_d = ca.cos(dth), ca.sin(dth)
    p_f = g_ff * vf**2 + vf * vt * (g_ft * cos_d + b_ft * sin_d)
    q_f = -b_ff * vf**2 + vf * vt * (g_ft * sin_d - b_ft * cos_d)
    p_t = g_tt * vt**2 + vf * vt * (g_tf * cos_d - b_tf * sin_d)
    q_t = -b_tt * vt**2 + vf * vt * (-g_tf * sin_d - b_tf * cos_d)
    cf, ct = _incidence(br.f, n), _incidence(br.t, n)
    il = net.impedance_loads
    g_il, b_il = impedance_load.admittance(_column(il.r_pu), _column(il.x_pu), nu)
    g_bus, b_bus = shunt.admittance(_column(net.g_shunt_pu), _column(net.b_shunt_pu), nu)
    to_node_il = _incidence(il.node, n)
    g_sh = g_bus + ca.mtimes(to_node_il, g_il)
    b_sh = b_bus + ca.mtimes(to_node_il, b_il)
    p_net = ca.mtimes(cf, p_f) + ca.mtimes(ct, p_t) + g_sh * vm**2
    q_net = ca.mtimes(cf, q_f) + ca.mtimes(ct, q_t) - b_sh * vm**2
    return p_net, q_net


def _two_ports(br: Branches, nu: Any) -> elements.BranchParts:
    """Every branch's two-port at the symbol nu by its line model, as columns: the law of
    the branches' first group for all, then each other group's rows set by its own."""
    (first, _), *others = br.model_groups
    columns = line_models.LineData(*(_column(column) for column in br.line_data))
    parts = [list(pair) for pair in first.two_port(columns, nu)]
    for model, k in others:
        own = model.two_port(line_models.LineData(*(_column(np.asarray(c)[k]) for c in br.line_data)), nu)
        rows = k.tolist()
        for pair, own_pair in zip(parts, own, strict=True):
            for i in range(2):
                value = ca.SX(pair[i]) if not isinstance(pair[i], ca.SX) else pair[i]
                value[rows] = own_pair[i]
                pair[i] = value
    return elements.BranchParts(*(tuple(pair) for pair in parts))


def _variable_bounds(
    case: Case, net: Network, layout: NlpLayout, sl: dict[str, slice], kp_ref: FloatArray, kq_ref: FloatArray, size: int
) -> tuple[FloatArray, FloatArray]:
    lbx, ubx = np.full(size, -np.inf), np.full(size, np.inf)
    vmin = np.where(np.isnan(net.vmin_pu), 0.5, net.vmin_pu)[layout.vm]
    vmax = np.where(np.isnan(net.vmax_pu), 1.5, net.vmax_pu)[layout.vm]
    lbx[sl["vm"]], ubx[sl["vm"]] = vmin, vmax
    opf = case.opf or {}
    band = opf.get("f_hz")
    if layout.has_dw and band is not None:
        f0 = float(case.base["f_hz"])
        lbx[sl["dw"]], ubx[sl["dw"]] = 2 * math.pi * (band[0] - f0), 2 * math.pi * (band[1] - f0)
    units = net.units
    lo, hi = decision_box(case, "kp", units.kp_rad_s_w)
    lbx[sl["kp"]], ubx[sl["kp"]] = lo / kp_ref, hi / kp_ref
    lo, hi = decision_box(case, "kq", units.kq_v_var)
    lbx[sl["kq"]], ubx[sl["kq"]] = lo / kq_ref, hi / kq_ref
    lbx[sl["v_set"]], ubx[sl["v_set"]] = decision_box(case, "v_set_pu", units.v_set_pu)
    lbx[sl["p_in"]] = 0.0
    return lbx, ubx
