"""Operating points of the averaged model: the equilibrium at a power-flow solution, the
energised flat start, and the projection that keeps Kirchhoff's law where only inductors
meet (after a breaker opens)."""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from mgflow import elements, kinds
from mgflow.case.model import Case
from mgflow.dynamics.model import Model
from mgflow.errors import ConvergenceError
from mgflow.kinds import impedance_load, line_models, shunt
from mgflow.network import Admittance, Branches, ComplexArray, FloatArray, IntArray, accumulate
from mgflow.pf.result import PowerFlowResult
from mgflow.pf.solve import solve

ACCURATE_PF_TOL_PU = (1e-12, 1e-10)


def accurate_power_flow(case: Case) -> PowerFlowResult:
    """The power flow of ``case`` solved as tightly as round-off lets it."""
    tight, loose = ACCURATE_PF_TOL_PU
    try:
        return solve(case, tol=tight)
    except ConvergenceError as error:
        if error.worst_mismatch is None or error.worst_mismatch > loose:
            raise
        return solve(case, tol=loose)


def power_flow_point(model: Model, pf: PowerFlowResult) -> tuple[FloatArray, FloatArray]:
    """(x, z) of the model at a power-flow solution: the equilibrium it must keep."""
    state = pf.single_state()
    v = state.vm_pu * np.exp(1j * state.theta_rad)
    return phasor_point(model, v, float(state.nu), np.asarray(state.u_v_pu, dtype=float))


def flat_point(model: Model) -> tuple[FloatArray, FloatArray]:
    """The network energised at nominal frequency with every unit holding v_set at angle 0 and
    the sources at their set-points; loads taken as their admittance at 1 p.u.: not an
    equilibrium (the power is not shared as the droops ask), the start of a transient."""
    net = model.net
    y_lil = Admittance(net).at(1.0).tolil()
    pl, src = net.power_loads, net.sources
    for k in range(len(pl.ids)):
        g_load, b_load = elements.power_admittance(1.0, pl.p_pu[k], pl.q_pu[k])
        y_lil[pl.node[k], pl.node[k]] += g_load + 1j * b_load
    fixed = np.zeros(net.n_node, dtype=bool)
    v = np.ones(net.n_node, dtype=complex)
    for s_k, kind in enumerate(src.kind):
        node = src.node[s_k]
        if kind == "pq":
            g_src, b_src = elements.power_admittance(1.0, src.p_pu[s_k], src.q_pu[s_k])
            y_lil[node, node] -= g_src + 1j * b_src
        else:
            fixed[node] = True
            v[node] = src.v_pu[s_k] * np.exp(1j * (src.angle_rad[s_k] if kind == "slack" else 0.0))
    fixed[net.units.node] = True
    v[net.units.node] = net.units.v_set_pu
    y = y_lil.tocsr()
    free = ~fixed
    if free.any():
        v[free] = scipy.sparse.linalg.spsolve(y[free][:, free].tocsc(), -(y[free][:, fixed] @ v[fixed]))
    u_v = np.zeros(len(net.secondary.restore_ids) if net.secondary is not None else 0)
    x, z = phasor_point(model, v, 1.0, u_v)
    if net.secondary is not None:
        x[model.state_index["secondary.xi_w"]] = net.secondary.angle0_rad - np.angle(v[net.secondary.node])
    # The linear solve took the pq sources as admittances: where only inductors meet, their
    # currents must still sum to zero, or the model would keep the difference for ever.
    none = np.zeros(0, dtype=np.int64)
    return project_invariants(model, x, none), z


def phasor_point(model: Model, v: ComplexArray, nu: float, u_v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The states in sinusoidal steady state at node voltages v and frequency nu: currents from
    the branch impedances, load admittances from their laws, each unit's filter and integrators
    as they are when its loops have settled, u_v the voltage-restoration outputs."""
    net, dyn = model.net, model.dynamics
    omega = net.omega_nom_rad_s
    xs, zs = np.zeros(model.n_x), np.zeros(model.n_z)
    xi, zi = model.state_index, model.algebraic_index

    def put(name: str, value: complex) -> None:
        target, idx = (xs, xi) if f"{name}.d" in xi else (zs, zi)
        target[idx[f"{name}.d"]] = value.real
        target[idx[f"{name}.q"]] = value.imag

    for k, node_id in enumerate(net.node_ids):
        if model.node_kind[k] != "source":
            put(f"{node_id}.v", complex(v[k]))
    vmag = np.abs(v)
    outflow = np.zeros(net.n_node, dtype=complex)
    br = net.branches
    # The series element of each branch's π (the time-domain models take the lumped ones,
    # whose charging is in the node capacitors below).
    g_s, b_s = _series_admittances(br, nu)
    currents = (v[br.f] / br.tap - v[br.t]) * (g_s + 1j * b_s)
    outflow += accumulate(br.f, currents / br.tap.conj(), net.n_node) - accumulate(br.t, currents, net.n_node)
    for b, name in enumerate(br.ids):
        if f"{name}.i.d" in xi:
            put(f"{name}.i", complex(currents[b]))
    il = net.impedance_loads
    g_il, b_il = impedance_load.admittance(il.r_pu, il.x_pu, nu)
    i_imp = v[il.node] * (g_il + 1j * b_il)
    outflow += accumulate(il.node, i_imp, net.n_node)
    for k, name in enumerate(il.ids):
        if f"{name}.i.d" in xi:
            put(f"{name}.i", complex(i_imp[k]))
    pl = net.power_loads
    g_load, b_load = kinds.load_admittances(pl, vmag[pl.node], vmag[pl.node] ** 2, nu, pl.p_pu, pl.q_pu)
    y_load = g_load + 1j * b_load
    outflow += accumulate(pl.node, y_load * v[pl.node], net.n_node)
    src = net.sources
    pq = np.array([kind == "pq" for kind in src.kind], dtype=bool)
    i_re, i_im = elements.power_current(v[src.node].real, v[src.node].imag, src.p_pu, src.q_pu)
    i_src = i_re + 1j * i_im
    outflow -= accumulate(src.node[pq], i_src[pq], net.n_node)
    for pq_k in np.flatnonzero(pq):
        put(f"{src.ids[pq_k]}.i", complex(i_src[pq_k]))
    g_sh, b_sh = shunt.admittance(net.g_shunt_pu, np.minimum(net.b_shunt_pu, 0.0), nu)
    outflow += (g_sh + 1j * b_sh) * v
    for name, y in zip(pl.ids, y_load, strict=True):
        xs[xi[f"{name}.g_pu"]] = y.real
        xs[xi[f"{name}.b_pu"]] = y.imag
    units, ud = net.units, dyn.units
    for u, dg_id in enumerate(units.ids):
        node = units.node[u]
        vc, i_o = complex(v[node]), complex(outflow[node])
        delta = float(np.angle(vc))
        if f"{dg_id}.delta" in xi:
            xs[xi[f"{dg_id}.delta"]] = delta
        s_out = vc * np.conj(i_o)
        xs[xi[f"{dg_id}.p_pu"]] = s_out.real
        xs[xi[f"{dg_id}.q_pu"]] = s_out.imag
        g_c, b_c = elements.capacitor_admittance(ud.b_f_pu[u], nu)  # the filter capacitor
        i_l = i_o + (g_c + 1j * b_c) * vc
        rot = np.exp(-1j * delta)
        v_o, i_ol, i_ll = vc * rot, i_o * rot, i_l * rot
        z_re, z_im = elements.series_impedance(ud.r_f_pu[u], ud.x_f_pu[u], nu)  # the filter inductor
        v_inv = v_o + (z_re + 1j * z_im) * i_ll
        put(f"{dg_id}.i_l", complex(i_ll))
        put(f"{dg_id}.gamma", complex((v_inv - 1j * ud.x_f_pu[u] * i_ll) / ud.kic_pu_s[u]))
        put(f"{dg_id}.phi", complex((i_ll - ud.kff[u] * i_ol - 1j * ud.b_f_pu[u] * v_o) / ud.kiv_pu_s[u]))
    sec = net.secondary
    if sec is not None:
        theta = float(np.angle(v[sec.node]))
        xs[xi["pll.theta"]] = theta
        xs[xi["pll.eta"]] = omega * (nu - 1.0) / dyn.pll_ki
        xs[xi["secondary.xi_w"]] = sec.angle0_rad - theta
        for c, bus in enumerate(sec.restore_ids):
            xs[xi[f"secondary.xi_v.{bus}"]] = u_v[c] / dyn.ki_v[c]
    for s_k, src_id in enumerate(src.ids):
        if src.kind[s_k] == "pv":
            xs[xi[f"{src_id}.delta"]] = float(np.angle(v[src.node[s_k]]))
            xs[xi[f"{src_id}.xi"]] = omega * (nu - 1.0) / dyn.source_ki[s_k]
    return xs, zs


def _series_admittances(br: Branches, nu: float) -> tuple[FloatArray, FloatArray]:
    """Each branch's series admittance at nu by its line model."""
    g_s, b_s = np.zeros(len(br.ids)), np.zeros(len(br.ids))
    for model, k in br.model_groups:
        line = line_models.LineData(*(np.asarray(column)[k] for column in br.line_data))
        g_s[k], b_s[k] = model.pi(line, nu).series
    return g_s, b_s


def project_invariants(model: Model, x: FloatArray, held: IntArray) -> FloatArray:
    """The currents nearest to x (in magnetic energy) for which Kirchhoff's law holds where only
    current states meet, leaving the ``held`` states alone: what the flux of the inductors does
    when a switch opens."""
    c = model.invariant_matrix()
    # Kirchhoff's law alone: a loop's flux keeps the value it has through the switching.
    kcl = np.array([inv.label.startswith("KCL") for inv in model.invariants], dtype=bool)
    if not kcl.any():
        return x
    c = c[kcl]
    weight = np.where(
        model.inductance_pu > 0.0, 1.0 / np.where(model.inductance_pu > 0.0, model.inductance_pu, 1.0), 0.0
    )
    weight[held] = 0.0
    residual = c @ x
    cw = c * weight
    correction = cw.T @ np.linalg.solve(cw @ c.T, residual)
    return np.asarray(x - correction, dtype=float)
