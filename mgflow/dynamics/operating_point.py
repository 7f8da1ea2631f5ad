"""Operating points of the averaged model: the equilibrium at a power-flow solution, the
energised flat start, and the projection that keeps Kirchhoff's law where only inductors
meet (after a breaker opens)."""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.linalg
from numpy.typing import NDArray

from mgflow import elements, kinds
from mgflow.case.model import Case
from mgflow.dynamics.model import Model
from mgflow.errors import ConvergenceError
from mgflow.kinds import impedance_load, line_models, shunt
from mgflow.kinds.stamp import Site, States
from mgflow.network import Admittance, Branches, ComplexArray, FloatArray, IntArray, Network, accumulate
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
    the sources at their set-points (a source holding |V| at its angle, or 0 where it holds
    none; a current source as the admittance of its injection at 1 p.u.); loads taken as their
    admittance at 1 p.u.: not an equilibrium (the power is not shared as the droops ask), the start of a transient."""
    net = model.net
    y_lil = Admittance(net).at(1.0).tolil()
    pl, src = net.power_loads, net.sources
    for k in range(len(pl.ids)):
        g_load, b_load = elements.power_admittance(1.0, pl.p_pu[k], pl.q_pu[k])
        y_lil[pl.node[k], pl.node[k]] += g_load + 1j * b_load
    fixed = np.zeros(net.n_node, dtype=bool)
    v = np.ones(net.n_node, dtype=complex)
    for s_k, kind in enumerate(kinds.source_kinds(src.kind)):
        node = src.node[s_k]
        if kind.fixes_v:
            fixed[node] = True
            v[node] = src.v_pu[s_k] * np.exp(1j * (src.angle_rad[s_k] if kind.fixes_angle else 0.0))
        else:
            # A current source as an admittance at 1 p.u.: less that drawing what it injects.
            g_src, b_src = elements.power_admittance(1.0, *kind.injection(src.p_pu[s_k], src.q_pu[s_k]))
            y_lil[node, node] -= g_src + 1j * b_src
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


class _Point:
    """The states (x) and algebraic variables (z) of a model being filled in by name."""

    def __init__(self, model: Model) -> None:
        self.x, self.z = np.zeros(model.n_x), np.zeros(model.n_z)
        self.x_index, self.z_index = model.state_index, model.algebraic_index

    def put(self, name: str, value: complex) -> None:
        """A phasor state's (or algebraic variable's) pair <name>.d, <name>.q."""
        target, idx = (self.x, self.x_index) if f"{name}.d" in self.x_index else (self.z, self.z_index)
        target[idx[f"{name}.d"]] = value.real
        target[idx[f"{name}.q"]] = value.imag

    def has_current(self, name: str) -> bool:
        return f"{name}.i.d" in self.x_index

    def put_states(self, states: States) -> None:
        """An element's states as its equilibrium face gives them: a complex value a pair."""
        for name, value in states.items():
            if isinstance(value, complex):
                self.put(name, value)
            else:
                self.x[self.x_index[name]] = value


def phasor_point(model: Model, v: ComplexArray, nu: float, u_v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The states in sinusoidal steady state at node voltages v and frequency nu: currents from
    the branch impedances, load admittances from their laws, each unit's filter and integrators
    as they are when its loops have settled, u_v the voltage-restoration outputs, each source's
    states by its kind (``SourceKind.equilibrium``)."""
    point = _Point(model)
    for k, node_id in enumerate(model.net.node_ids):
        if model.node_kind[k] != "source":
            point.put(f"{node_id}.v", complex(v[k]))
    outflow, i_src = _network_equilibrium(model, point, v, nu)
    _unit_equilibria(model, point, v, nu, outflow)
    _secondary_equilibrium(model, point, v, nu, u_v)
    net = model.net
    for s, kind in enumerate(kinds.source_kinds(net.sources.kind)):
        site = Site(s, net.sources.ids[s], complex(v[net.sources.node[s]]), nu, net.omega_nom_rad_s, model.dynamics)
        point.put_states(kind.equilibrium(site, complex(i_src[s])))
    return point.x, point.z


def _network_equilibrium(model: Model, point: _Point, v: ComplexArray, nu: float) -> tuple[ComplexArray, ComplexArray]:
    """The current every node leaves to the network's elements (what the units there supply),
    with the branches', loads' and sources' states; and every source's current."""
    net = model.net
    vmag = np.abs(v)
    outflow = np.zeros(net.n_node, dtype=complex)
    br = net.branches
    # The series element of each branch's π (the time-domain models take the lumped ones,
    # whose charging is in the node capacitors).
    g_s, b_s = _series_admittances(br, nu)
    currents = (v[br.f] / br.tap - v[br.t]) * (g_s + 1j * b_s)
    outflow += accumulate(br.f, currents / br.tap.conj(), net.n_node) - accumulate(br.t, currents, net.n_node)
    for b, name in enumerate(br.ids):
        if point.has_current(name):
            point.put(f"{name}.i", complex(currents[b]))
    il = net.impedance_loads
    g_il, b_il = impedance_load.admittance(il.r_pu, il.x_pu, nu)
    i_imp = v[il.node] * (g_il + 1j * b_il)
    outflow += accumulate(il.node, i_imp, net.n_node)
    for k, name in enumerate(il.ids):
        if point.has_current(name):
            point.put(f"{name}.i", complex(i_imp[k]))
    pl = net.power_loads
    g_load, b_load = kinds.load_admittances(pl, vmag[pl.node], vmag[pl.node] ** 2, nu, pl.p_pu, pl.q_pu)
    y_load = g_load + 1j * b_load
    outflow += accumulate(pl.node, y_load * v[pl.node], net.n_node)
    for name, y in zip(pl.ids, y_load, strict=True):
        point.x[point.x_index[f"{name}.g_pu"]] = y.real
        point.x[point.x_index[f"{name}.b_pu"]] = y.imag
    i_src, driving = _source_currents(net, v)
    outflow -= accumulate(net.sources.node[driving], i_src[driving], net.n_node)
    g_sh, b_sh = shunt.admittance(net.g_shunt_pu, np.minimum(net.b_shunt_pu, 0.0), nu)
    outflow += (g_sh + 1j * b_sh) * v
    return outflow, i_src


def _source_currents(net: Network, v: ComplexArray) -> tuple[ComplexArray, NDArray[np.bool_]]:
    """The current every source drives at v by its kind (``SourceKind.injected``), and which
    sources drive one (the others hold their node's voltage)."""
    src = net.sources
    i_src = np.zeros(len(src.ids), dtype=complex)
    driving = np.zeros(len(src.ids), dtype=bool)
    names = np.array(src.kind, dtype=object)
    for name in dict.fromkeys(src.kind):
        rows = names == name
        current = kinds.SOURCE_KINDS[name].injected(v[src.node[rows]], src.p_pu[rows], src.q_pu[rows])
        if current is not None:
            i_src[rows], driving[rows] = current, True
    return i_src, driving


def _unit_equilibria(model: Model, point: _Point, v: ComplexArray, nu: float, outflow: ComplexArray) -> None:
    """Each unit's inverter with its loops settled, in its own frame: its power filter at the
    power it delivers, its filter's currents and its integrators holding the bridge voltage."""
    units, ud, xi = model.net.units, model.dynamics.units, point.x_index
    for u, dg_id in enumerate(units.ids):
        node = units.node[u]
        vc, i_o = complex(v[node]), complex(outflow[node])
        delta = float(np.angle(vc))
        if f"{dg_id}.delta" in xi:  # the first unit of a droop island is the angle reference
            point.x[xi[f"{dg_id}.delta"]] = delta
        s_out = vc * np.conj(i_o)
        point.x[xi[f"{dg_id}.p_pu"]] = s_out.real
        point.x[xi[f"{dg_id}.q_pu"]] = s_out.imag
        g_c, b_c = elements.capacitor_admittance(ud.b_f_pu[u], nu)  # the filter capacitor
        i_l = i_o + (g_c + 1j * b_c) * vc
        rot = np.exp(-1j * delta)
        v_o, i_ol, i_ll = vc * rot, i_o * rot, i_l * rot
        z_re, z_im = elements.series_impedance(ud.r_f_pu[u], ud.x_f_pu[u], nu)  # the filter inductor
        v_inv = v_o + (z_re + 1j * z_im) * i_ll
        point.put(f"{dg_id}.i_l", complex(i_ll))
        point.put(f"{dg_id}.gamma", complex((v_inv - 1j * ud.x_f_pu[u] * i_ll) / ud.kic_pu_s[u]))
        point.put(f"{dg_id}.phi", complex((i_ll - ud.kff[u] * i_ol - 1j * ud.b_f_pu[u] * v_o) / ud.kiv_pu_s[u]))


def _secondary_equilibrium(model: Model, point: _Point, v: ComplexArray, nu: float, u_v: FloatArray) -> None:
    """The PLL locked at the restoration bus's angle and frequency, the restorations' integrators
    holding their outputs."""
    net, dyn, xs, xi = model.net, model.dynamics, point.x, point.x_index
    sec = net.secondary
    if sec is None:
        return
    theta = float(np.angle(v[sec.node]))
    xs[xi["pll.theta"]] = theta
    xs[xi["pll.eta"]] = net.omega_nom_rad_s * (nu - 1.0) / dyn.pll_ki
    xs[xi["secondary.xi_w"]] = sec.angle0_rad - theta
    for c, bus in enumerate(sec.restore_ids):
        xs[xi[f"secondary.xi_v.{bus}"]] = u_v[c] / dyn.ki_v[c]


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
