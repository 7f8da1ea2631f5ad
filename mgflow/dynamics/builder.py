"""The averaged model's equations, written element by element (see ``mgflow.dynamics.model``
for the model they make).

Each stamp is a function of two arguments: the tables it writes (``_Tables``: the symbols,
each state's derivative, the current leaving each node and the current units inject) and
the context it reads (``_Context``: the network, the node voltages, the unit states, the
secondary control's outputs, the frame's speed). The context is complete before the first
stamp runs; ``build_model`` calls the stamps in the one order the data needs (the units
measure the current that the branches and loads leave at their node).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

from mgflow import devices, elements, kinds
from mgflow.case.model import Case
from mgflow.dynamics.complex_sx import ZERO, Cx
from mgflow.dynamics.model import Invariant, Model, StationaryParts, droop_slopes_pu
from mgflow.dynamics.parameters import Dynamics, compile_dynamics, node_capacitance_pu
from mgflow.errors import CaseError
from mgflow.kinds import line_models, shunt
from mgflow.network import FloatArray, IntArray, Network, compile_network, refuse_unsupported


class _Symbols:
    """Named scalar symbols of one kind (states, algebraic variables or parameters)."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.names: list[str] = []
        self.symbols: list[Any] = []

    def add(self, name: str) -> Any:
        symbol = ca.SX.sym(f"{self.prefix}{len(self.names)}")
        self.names.append(name)
        self.symbols.append(symbol)
        return symbol

    def add_complex(self, name: str) -> Cx:
        return Cx(self.add(f"{name}.d"), self.add(f"{name}.q"))

    def vector(self) -> Any:
        return ca.vertcat(*self.symbols) if self.symbols else ca.SX(0, 1)

    def index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.names)}


@dataclass
class _Tables:
    """What the stamps write."""

    n_node: int
    x: _Symbols = field(default_factory=lambda: _Symbols("x"))
    z: _Symbols = field(default_factory=lambda: _Symbols("z"))
    par: _Symbols = field(default_factory=lambda: _Symbols("p"))
    bridge: _Symbols = field(default_factory=lambda: _Symbols("u"))  # stationary frame: bridge voltages
    reference: list[Any] = field(default_factory=list)  # per unit, its modulating voltage (re, im)
    nominal: list[float] = field(default_factory=list)  # each parameter's value
    rhs: dict[str, Any] = field(default_factory=dict)  # state name -> its derivative
    outflow: list[Cx] = field(default_factory=list)  # per node, the current leaving it
    injection: list[Cx] = field(default_factory=list)  # per node, the current units inject
    # Per node, the current states that leave it: (column of the .d state, its coefficient
    # in the current leaving, d(state)/dt).
    leaving: dict[int, list[tuple[int, complex, Cx]]] = field(default_factory=dict)
    inductance_of: dict[str, float] = field(default_factory=dict)  # current state -> its reactance
    probes: list[tuple[str, Cx]] = field(default_factory=list)  # injected nodes and their currents

    def __post_init__(self) -> None:
        self.outflow = [ZERO] * self.n_node
        self.injection = [ZERO] * self.n_node
        self.leaving = {k: [] for k in range(self.n_node)}

    def parameter(self, name: str, value: float) -> Any:
        self.nominal.append(float(value))
        return self.par.add(name)

    def set_rhs(self, name: str, value: Cx | Any) -> None:
        if isinstance(value, Cx):
            self.rhs[f"{name}.d"], self.rhs[f"{name}.q"] = value.re, value.im
        else:
            self.rhs[name] = value

    def current_into(self, node: int, name: str, i: Cx, di: Cx) -> None:
        """The complex current state ``name``, i (its derivative di), entering ``node``:
        Kirchhoff's law, and its derivative where only current states meet, see it."""
        self.set_rhs(name, di)
        self.leaving[node].append((self.x.names.index(f"{name}.d"), -1.0, di))
        self.outflow[node] = self.outflow[node] - i

    def complex(self, re: Any, im: Any) -> Cx:
        """A phasor from its parts (the kinds build theirs here: they do not import CasADi)."""
        return Cx(re, im)

    def polar(self, magnitude: Any, angle_rad: Any) -> Cx:
        return Cx(magnitude * ca.cos(angle_rad), magnitude * ca.sin(angle_rad))

    def current_state(self, name: str, reactance_pu: float) -> tuple[Cx, int]:
        """A complex current state and the column of its .d part."""
        self.inductance_of[f"{name}.d"] = self.inductance_of[f"{name}.q"] = reactance_pu
        return self.x.add_complex(name), len(self.x.names) - 2


@dataclass(frozen=True)
class _Parameters:
    """What events and studies change without rebuilding."""

    load_p: list[Any]
    load_q: list[Any]
    imp_scale: list[Any]
    unit_on: list[Any]
    unit_mp: list[Any]
    unit_nq: list[Any]
    unit_vset: list[Any]
    sec_on: Any


@dataclass(frozen=True)
class _Context:
    """What the stamps read."""

    case: Case
    net: Network
    dyn: Dynamics
    kinds: list[str]  # per node: source, capacitive, algebraic, inductive
    b_node: FloatArray  # per node: the susceptance of its capacitors at f*
    par: _Parameters
    v: list[Cx]  # per node: its voltage (a constant, a state or an algebraic variable)
    unit_x: list[dict[str, Any]]  # per unit: its states
    u_w: Any  # the frequency restoration's output, rad/s
    u_v: list[Any]  # per voltage-restoration controller, its output
    frame: Any  # the frame's speed, p.u. (0 in the stationary frame)
    nu: Any  # the network's frequency, p.u., as frequency-dependent loads see it
    time: Any  # the time, s (read only in the stationary frame: the slack turns with it)

    @property
    def omega(self) -> float:
        return self.net.omega_nom_rad_s

    @property
    def stationary(self) -> bool:
        return isinstance(self.frame, float) and self.frame == 0.0

    def unit_nu(self, u: int) -> Any:
        return _unit_nu(self.net, self.par, self.unit_x, self.u_w, u)


def build_model(
    case: Case, net: Network | None = None, *, stationary: bool = False, injected: tuple[str, ...] = ()
) -> Model:
    """The averaged model of ``case`` (optionally on its already compiled network).

    ``stationary``: the network in the stationary (alpha-beta) frame with the angles absolute
    and each unit's bridge voltage an input (``Model.stationary``), the form the switched model
    integrates. A droop-only island has no clock: its time symbol is then the first unit's
    angle over omega*, every rate is divided by that unit's frequency (p.u.), and a period of
    that "time" is one turn of the unit, whatever the island's frequency.

    ``injected``: nodes that get a sinusoidal current source each (``_injections``), the
    small-signal probe of ``mgflow simulate``'s inject event and of the closed-loop scan;
    without them the model is the case's alone.
    """
    net = net if net is not None else compile_network(case)
    dyn = compile_dynamics(net)
    _check_supported(case, net, line_models.PSS if stationary else line_models.TIME_DOMAIN)
    b_node = node_capacitance_pu(net)
    b_node[net.units.node] += dyn.units.b_f_pu
    node_kinds = _node_kinds(case, net)
    tables = _Tables(net.n_node)
    time = ca.SX.sym("t")
    par = _parameters(tables, net)
    v = _node_voltages(tables, net, node_kinds, time if stationary else None)
    unit_x = _unit_states(tables, net, dyn, net.omega_nom_rad_s * time if stationary else 0.0)
    # A droop island (no secondary control, so no u_w) turns with its first unit.
    nu = 1.0 if net.frequency_fixed else _unit_nu(net, par, unit_x, 0.0, 0)
    frame = 0.0 if stationary else nu
    u_w, u_v = _secondary(tables, net, dyn, v, par, frame)
    context = _Context(case, net, dyn, node_kinds, b_node, par, v, unit_x, u_w, u_v, frame, nu, time)
    for stamp in (_branches, _impedance_loads, _power_loads, _source_currents, _shunts):
        stamp(tables, context)
    _injections(tables, context, injected)
    unit_out = _units(tables, context)
    source_out = _source_controls(tables, context)
    alg = _node_equations(tables, context)
    return _assemble(tables, context, alg, unit_out, source_out)


def _parameters(t: _Tables, net: Network) -> _Parameters:
    units, pl, il = net.units, net.power_loads, net.impedance_loads
    mp, nq = droop_slopes_pu(net, units.kp_rad_s_w, units.kq_v_var)
    return _Parameters(
        load_p=[t.parameter(f"{i}.p_pu", v) for i, v in zip(pl.ids, pl.p_pu, strict=True)],
        load_q=[t.parameter(f"{i}.q_pu", v) for i, v in zip(pl.ids, pl.q_pu, strict=True)],
        imp_scale=[t.parameter(f"{i}.scale", 1.0) for i in il.ids],
        unit_on=[t.parameter(f"{i}.connected", 1.0) for i in units.ids],
        unit_mp=[t.parameter(f"{i}.mp_pu", v) for i, v in zip(units.ids, mp, strict=True)],
        unit_nq=[t.parameter(f"{i}.nq_pu", v) for i, v in zip(units.ids, nq, strict=True)],
        unit_vset=[t.parameter(f"{i}.v_set_pu", v) for i, v in zip(units.ids, units.v_set_pu, strict=True)],
        sec_on=t.parameter("secondary.on", 1.0) if net.secondary is not None else 0.0,
    )


def _node_voltages(t: _Tables, net: Network, node_kinds: list[str], time: Any | None) -> list[Cx]:
    """``time`` given: the stationary frame, where a source's fixed phasor turns at omega*.
    A node held by a source has the voltage its kind holds (``SourceKind.voltage``)."""
    source_kinds = kinds.source_kinds(net.sources.kind)
    src_at = {int(node): s for s, node in enumerate(net.sources.node) if source_kinds[s].fixes_v}
    v: list[Cx] = []
    for k, node_id in enumerate(net.node_ids):
        if node_kinds[k] == "source":
            s = src_at[k]
            held = source_kinds[s].voltage(t, net, s, time)
            if held is None:
                raise TypeError(f"source kind {source_kinds[s].name} holds |V| but its voltage face gives none")
            v.append(held)
        elif node_kinds[k] == "capacitive":
            v.append(t.x.add_complex(f"{node_id}.v"))
        else:
            v.append(t.z.add_complex(f"{node_id}.v"))
    return v


def _unit_states(t: _Tables, net: Network, dyn: Dynamics, first_angle: Any) -> list[dict[str, Any]]:
    """The first unit of a droop island is the angle reference: ``first_angle`` (zero in
    its own frame, omega* t in the stationary frame, where t is its angle over omega*)."""
    frame_unit = not net.frequency_fixed
    states = []
    for u, dg_id in enumerate(net.units.ids):
        x = t.x
        states.append(
            {
                "delta": first_angle if (frame_unit and u == 0) else x.add(f"{dg_id}.delta"),
                "p": x.add(f"{dg_id}.p_pu"),
                "q": x.add(f"{dg_id}.q_pu"),
                "phi": x.add_complex(f"{dg_id}.phi"),
                "gamma": x.add_complex(f"{dg_id}.gamma"),
                "il": t.current_state(f"{dg_id}.i_l", float(dyn.units.x_f_pu[u]))[0],
            }
        )
    return states


def _unit_nu(net: Network, par: _Parameters, unit_x: list[dict[str, Any]], u_w: Any, u: int) -> Any:
    """The unit's frequency (p.u.) by its kind's law (``UnitKind.frequency``)."""
    units = net.units
    kind = kinds.UNIT_CODES[int(units.control[u])]
    return kind.frequency(unit_x[u]["p"], units.p_set_pu[u], par.unit_mp[u], u_w, net.omega_nom_rad_s)


def _secondary(
    t: _Tables, net: Network, dyn: Dynamics, v: list[Cx], par: _Parameters, frame: float
) -> tuple[Any, list[Any]]:
    """The SRF-PLL at the frequency-restoration bus and the restoration PIs (eq. 1.7-1.8),
    as (u_w, u_v per controller); the frame turns at omega* (frame 1) or stands (0)."""
    sec, omega = net.secondary, net.omega_nom_rad_s
    if sec is None:
        return 0.0, []
    x = t.x
    theta, eta, xi_w = x.add("pll.theta"), x.add("pll.eta"), x.add("secondary.xi_w")
    vm = v[sec.node]
    v_q = vm.im * ca.cos(theta) - vm.re * ca.sin(theta)
    omega_pll = omega + dyn.pll_kp * v_q + dyn.pll_ki * eta
    t.set_rhs("pll.theta", omega_pll - omega * frame)
    t.set_rhs("pll.eta", v_q)
    t.set_rhs("secondary.xi_w", par.sec_on * (omega - omega_pll))
    u_w = par.sec_on * devices.restoration_pi(omega - omega_pll, xi_w, dyn.kp_w, sec.ki)
    u_v = []
    for c, bus in enumerate(sec.restore_ids):
        xi_v = x.add(f"secondary.xi_v.{bus}")
        err = sec.v_ref_pu[c] - v[sec.restore_node[c]].abs()
        t.set_rhs(f"secondary.xi_v.{bus}", par.sec_on * err)
        u_v.append(par.sec_on * devices.restoration_pi(err, xi_v, dyn.kp_v[c], dyn.ki_v[c]))
    return u_w, u_v


def _inductor(c: _Context, i: Cx, drive: Cx, r_pu: float, x_pu: float) -> Cx:
    """di/dt of an RL branch driven by ``drive``: L di/dt = drive - Z(frame) i, the
    element's impedance at the frame's speed (its steady state is the phasor law)."""
    z = Cx(*elements.series_impedance(r_pu, x_pu, c.frame))
    return (drive - i * z) * (c.omega / x_pu)


def _branches(t: _Tables, c: _Context) -> None:
    """Lines and feeders (MATPOWER's model: the tap at the from end)."""
    br, v = c.net.branches, c.v
    feeder_unit = {br.n_lines + k: u for k, u in enumerate(_units_with_feeder(c.case))}
    for b in range(len(br.ids)):
        f, to = int(br.f[b]), int(br.t[b])
        tap = complex(br.tap[b])
        drive = v[f] * (1.0 / tap) - v[to]
        on = c.par.unit_on[feeder_unit[b]] if b in feeder_unit else 1.0
        if br.x_pu[b] > 0.0:
            i, column = t.current_state(f"{br.ids[b]}.i", float(br.x_pu[b]))
            di = _inductor(c, i, drive, float(br.r_pu[b]), float(br.x_pu[b])) * on
            t.set_rhs(f"{br.ids[b]}.i", di)
            t.leaving[f].append((column, 1.0 / tap.conjugate(), di))
            t.leaving[to].append((column, -1.0, di))
        else:
            i = drive * (on / br.r_pu[b])
        t.outflow[f] = t.outflow[f] + i * (1.0 / tap.conjugate())
        t.outflow[to] = t.outflow[to] - i


def _impedance_loads(t: _Tables, c: _Context) -> None:
    il = c.net.impedance_loads
    for k, load_id in enumerate(il.ids):
        node = int(il.node[k])
        s = c.par.imp_scale[k]
        if il.x_pu[k] > 0.0:
            i, column = t.current_state(f"{load_id}.i", float(il.x_pu[k]))
            # The admittance scaled by s: drive s v through r and x.
            di = _inductor(c, i, c.v[node] * s, float(il.r_pu[k]), float(il.x_pu[k]))
            t.set_rhs(f"{load_id}.i", di)
            t.leaving[node].append((column, 1.0, di))
        else:
            i = c.v[node] * (s / il.r_pu[k])
        t.outflow[node] = t.outflow[node] + i


def _power_loads(t: _Tables, c: _Context) -> None:
    """An admittance that follows the power with a lag, so that a power load acts as an
    impedance to fast changes (a constant-power load fed through inductors alone is
    unstable) and draws exactly its power in steady state."""
    pl = c.net.power_loads
    for k, load_id in enumerate(pl.ids):
        node = int(pl.node[k])
        v = c.v[node]
        kind = kinds.load_kind_at(pl, k)
        parameters = (getattr(pl, column)[k] for column in kind.parameters)
        y = Cx(t.x.add(f"{load_id}.g_pu"), t.x.add(f"{load_id}.b_pu"))
        target = Cx(*kind.admittance(v.abs(), v.abs2(), c.nu, c.par.load_p[k], c.par.load_q[k], *parameters))
        tau = c.dyn.load_time_constant_s[k]
        t.set_rhs(f"{load_id}.g_pu", (target.re - y.re) / tau)
        t.set_rhs(f"{load_id}.b_pu", (target.im - y.im) / tau)
        t.outflow[node] = t.outflow[node] + v * y


def _source_currents(t: _Tables, c: _Context) -> None:
    """The current every source drives into the network, by its kind (``SourceKind.current``)."""
    for s, kind in enumerate(kinds.source_kinds(c.net.sources.kind)):
        kind.current(t, c, s)


def _injections(t: _Tables, c: _Context, nodes: tuple[str, ...]) -> None:
    """A current source into each node, i = y: its state y is the current in the frame, and
    it turns at the source's stationary frequency less the frame's, y' = j (2 pi f - omega*
    frame) y, so that y rotated by the frame's angle is I e^{j 2 pi f t} exactly, whatever
    the frame does. f (``<node>.inj.f_hz``, negative for a negative-sequence source) is a
    parameter; the amplitude and phase are the state's, so a source starts when an event
    sets y. It enters Kirchhoff's law as a pq source's current does (``_Tables.current_into``)."""
    index = {node_id: k for k, node_id in enumerate(c.net.node_ids)}
    for node_id in nodes:
        if node_id not in index:
            known = ", ".join(c.net.node_ids)
            raise CaseError(f"a current source at {node_id!r}: no such node (the nodes are {known})")
        k = index[node_id]
        f_hz = t.parameter(f"{node_id}.inj.f_hz", c.omega / (2.0 * np.pi))
        y = t.x.add_complex(f"{node_id}.inj")
        t.current_into(k, f"{node_id}.inj", y, y.j() * (2.0 * np.pi * f_hz - c.omega * c.frame))
        t.probes.append((node_id, y))


def _shunts(t: _Tables, c: _Context) -> None:
    """Bus conductances and reactors; capacitors are node states, except at a stiff source,
    which carries them quasi-statically."""
    net = c.net
    for k in range(net.n_node):
        g, reactor = float(net.g_shunt_pu[k]), min(float(net.b_shunt_pu[k]), 0.0)
        capacitor = c.b_node[k] if c.kinds[k] == "source" else 0.0
        if reactor < 0.0 and c.stationary:
            raise CaseError(
                "a shunt reactor (bs_kvar < 0) is not in the stationary-frame model (mgflow pss) in "
                "this version: an inductance there is a state, not an admittance",
                c.case.source,
                "buses",
                str(net.node_ids[k]),
                "bs_kvar",
            )
        y = Cx(*shunt.admittance(g, reactor, c.frame)) if reactor < 0.0 else Cx(g, 0.0)
        if capacitor != 0.0:
            y = y + Cx(*elements.capacitor_admittance(capacitor, c.frame))
        if g != 0.0 or reactor != 0.0 or capacitor != 0.0:
            t.outflow[k] = t.outflow[k] + c.v[k] * y


def _units(t: _Tables, c: _Context) -> tuple[list[Any], list[Any], list[Any]]:
    """Each unit in its own frame: power filter, its kind's outer control (``UnitKind``'s
    frequency and voltage reference), voltage and current PI loops with decoupling and
    feed-forward, averaged inverter, filter inductor (Pogaku et al. 2007); its (P, Q,
    frequency) outputs."""
    units, ud, omega, par = c.net.units, c.dyn.units, c.omega, c.par
    p_out, q_out, nu_out = [], [], []
    for u, dg_id in enumerate(units.ids):
        own, on = c.unit_x[u], par.unit_on[u]
        node = int(units.node[u])
        delta = own["delta"]
        v_o = c.v[node].rotated(-delta)
        i_o = t.outflow[node].rotated(-delta)
        p_meas, q_meas = c.v[node].power_with(t.outflow[node])
        nu_u = c.unit_nu(u)
        p_out.append(p_meas)
        q_out.append(q_meas)
        nu_out.append(nu_u)
        u_v = c.u_v[units.controller[u]] if units.controller[u] >= 0 else None
        kind = kinds.UNIT_CODES[int(units.control[u])]
        v_ref = kind.voltage_reference(own["q"], par.unit_vset[u], units.q_set_pu[u], par.unit_nq[u], u_v)
        if not isinstance(delta, float):
            t.set_rhs(f"{dg_id}.delta", on * omega * (nu_u - c.frame))
        t.set_rhs(f"{dg_id}.p_pu", on * ud.power_filter_rad_s[u] * (p_meas - own["p"]))
        t.set_rhs(f"{dg_id}.q_pu", on * ud.power_filter_rad_s[u] * (q_meas - own["q"]))
        e_v = Cx(v_ref - v_o.re, -v_o.im)
        t.set_rhs(f"{dg_id}.phi", e_v * on)
        il_ref = i_o * ud.kff[u] + v_o.j() * ud.b_f_pu[u] + e_v * ud.kpv_pu[u] + own["phi"] * ud.kiv_pu_s[u]
        e_i = il_ref - own["il"]
        t.set_rhs(f"{dg_id}.gamma", e_i * on)
        v_inv = own["il"].j() * ud.x_f_pu[u] + e_i * ud.kpc_pu[u] + own["gamma"] * ud.kic_pu_s[u]
        drive = _bridge(t, c, u, v_inv) - v_o - own["il"] * ud.r_f_pu[u]
        di_l = drive * (omega / ud.x_f_pu[u]) - own["il"].j() * (nu_u * omega)  # in the unit's frame
        t.set_rhs(f"{dg_id}.i_l", di_l * on)
        t.injection[node] = t.injection[node] + own["il"].rotated(delta) * on
    return p_out, q_out, nu_out


def _bridge(t: _Tables, c: _Context, u: int, v_inv: Cx) -> Cx:
    """The voltage the unit's bridge makes, in its frame: the averaged bridge makes v_inv; in
    the stationary frame it is an input (the switched or averaged bridge of ``mgflow.periodic``)
    and v_inv, turned to that frame, the reference it is asked to follow."""
    if not c.stationary:
        return v_inv
    delta = c.unit_x[u]["delta"]
    reference = v_inv.rotated(delta)
    t.reference += [reference.re, reference.im]
    return t.bridge.add_complex(f"{c.net.units.ids[u]}.bridge").rotated(-delta)


def _source_controls(t: _Tables, c: _Context) -> tuple[list[Any], list[Any], list[Any]]:
    """The power of every source and the frequency (p.u.) of each that sets one, with the
    states of its control, by its kind (``SourceKind.control``)."""
    p_out: list[Any] = []
    q_out: list[Any] = []
    nu_out: list[Any] = []
    for s, kind in enumerate(kinds.source_kinds(c.net.sources.kind)):
        p_s, q_s, nu_s = kind.control(t, c, s)
        p_out.append(p_s)
        q_out.append(q_s)
        if nu_s is not None:
            nu_out.append(nu_s if isinstance(nu_s, ca.SX) else ca.SX(nu_s))
    return p_out, q_out, nu_out


def _node_equations(t: _Tables, c: _Context) -> list[Any]:
    """Capacitor voltages as states; Kirchhoff's law where the node has algebraic
    currents; its derivative where only current states meet."""
    net, omega = c.net, c.omega
    alg: list[Any] = []
    unit_at = {int(node): u for u, node in enumerate(net.units.node)}
    for k, node_id in enumerate(net.node_ids):
        kind = c.kinds[k]
        if kind == "capacitive":
            net_current = t.injection[k] - t.outflow[k]
            # C dv/dt = i - Y_C(frame) v: the capacitor's admittance at the frame's speed
            y_c = Cx(*elements.capacitor_admittance(c.b_node[k], c.frame))
            dv = (net_current - c.v[k] * y_c) * (omega / c.b_node[k])
            # The filter capacitor of a disconnected unit (behind its feeder) is frozen too.
            on = c.par.unit_on[unit_at[k]] if k >= net.n_bus and k in unit_at else 1.0
            t.set_rhs(f"{node_id}.v", dv * on)
        elif kind == "algebraic":
            alg += [t.outflow[k].re, t.outflow[k].im]
        elif kind == "inductive":
            total = ZERO
            for _, coefficient, di in t.leaving[k]:
                total = total + di * coefficient
            alg += [total.re, total.im]
    return alg


def _invariants(t: _Tables, c: _Context) -> list[Invariant]:
    net, index = c.net, t.x.index()
    found = []
    for k, node_id in enumerate(net.node_ids):
        if c.kinds[k] != "inductive":
            continue
        cols = np.array([col for col, _, _ in t.leaving[k]], dtype=np.int64)
        coef = np.array([w for _, w, _ in t.leaving[k]], dtype=complex)
        both = np.concatenate([cols, cols + 1])
        # Re(sum a i) = sum Re(a) i_d - Im(a) i_q ; Im(sum a i) = sum Im(a) i_d + Re(a) i_q
        found.append(Invariant(f"KCL {node_id} d", both, np.concatenate([coef.real, -coef.imag])))
        found.append(Invariant(f"KCL {node_id} q", both, np.concatenate([coef.imag, coef.real])))
    found += _loop_fluxes(net, index)
    if net.secondary is not None:
        columns = np.array([index["secondary.xi_w"], index["pll.theta"]], dtype=np.int64)
        found.append(Invariant("secondary angle reference", columns, np.array([1.0, 1.0])))
    return found


def lossless_loops(f: IntArray, t: IntArray, tap: np.ndarray, n_node: int) -> np.ndarray:
    """The weights l (one row per loop, complex, over the given branches) for which the sum
    of l_b (v_f / tap_b - v_t) vanishes whatever the node voltages: the null space of the
    branches' drive matrix, transposed. With unit taps it is the cycle space (m - n + c
    loops); a loop whose taps do not multiply to one around it is no such loop (its
    voltages do not cancel), though two of them joined by a path make one."""
    if not len(f):
        return np.zeros((0, 0), dtype=complex)
    drive = np.zeros((n_node, len(f)), dtype=complex)
    columns = np.arange(len(f))
    np.add.at(drive, (f, columns), 1.0 / tap)
    np.add.at(drive, (t, columns), -1.0)
    return np.asarray(scipy.linalg.null_space(drive).T, dtype=complex)


def _loop_fluxes(net: Network, index: dict[str, int]) -> list[Invariant]:
    """The flux sum(l_b x_b i_b) of each loop of lossless (r = 0) inductive branches: its
    derivative is omega* sum(l_b drive_b) - j frame omega* psi = -j frame omega* psi, so psi
    stays at its start in the stationary frame (a Floquet multiplier of exactly 1) and
    turns with the frame in the rotating one (modes at +-j omega* nu, real part exactly 0).
    Every node voltage counts as free, a source's too (a slack's perturbation is zero, but
    the stationary frame's slack turns): only the loops whose voltages cancel identically."""
    br = net.branches
    lossless = np.flatnonzero((br.r_pu == 0.0) & (br.x_pu > 0.0))
    loops = lossless_loops(br.f[lossless], br.t[lossless], br.tap[lossless].astype(complex), net.n_node)
    d_cols = np.array([index[f"{br.ids[b]}.i.d"] for b in lossless], dtype=np.int64)
    both = np.concatenate([d_cols, d_cols + 1])
    found = []
    for n, weights in enumerate(loops):
        psi = weights * br.x_pu[lossless]
        # psi = sum a i: Re = sum Re(a) i_d - Im(a) i_q ; Im = sum Im(a) i_d + Re(a) i_q
        found.append(Invariant(f"loop flux {n + 1} d", both, np.concatenate([psi.real, -psi.imag])))
        found.append(Invariant(f"loop flux {n + 1} q", both, np.concatenate([psi.imag, psi.real])))
    return found


def _disconnection_sets(t: _Tables, net: Network) -> tuple[list[IntArray], list[IntArray]]:
    """Per unit, the states frozen when it is disconnected and the currents set to zero."""
    index = t.x.index()
    frozen_sets, current_sets = [], []
    for u, dg_id in enumerate(net.units.ids):
        frozen = [i for name, i in index.items() if name.startswith(f"{dg_id}.")]
        node_id = net.node_ids[net.units.node[u]]
        currents = [index[f"{dg_id}.i_l.d"], index[f"{dg_id}.i_l.q"]]
        if net.units.node[u] >= net.n_bus:
            frozen += [index[f"{node_id}.v.d"], index[f"{node_id}.v.q"]]
            if f"{dg_id}.feeder.i.d" in index:  # a resistive feeder carries no state
                currents = [index[f"{dg_id}.feeder.i.d"], index[f"{dg_id}.feeder.i.q"], *currents]
        frozen_sets.append(np.array(sorted(frozen), dtype=np.int64))
        current_sets.append(np.array(currents, dtype=np.int64))
    return frozen_sets, current_sets


def _assemble(
    t: _Tables,
    c: _Context,
    alg: list[Any],
    unit_out: tuple[list[Any], list[Any], list[Any]],
    source_out: tuple[list[Any], list[Any], list[Any]],
) -> Model:
    net, x, units, unit_on = c.net, t.x, c.net.units, c.par.unit_on
    unit_p, unit_q, unit_nu = unit_out
    # The system frequency: the mean of the connected units'; once every unit is off,
    # that of the slack and pv sources that hold the network.
    source_nu: Any = sum(source_out[2]) / len(source_out[2]) if source_out[2] else ca.SX(1.0)
    if units.ids:
        on_sum = sum(unit_on)
        unit_mean = sum(on * nu for on, nu in zip(unit_on, unit_nu, strict=True)) / ca.fmax(on_sum, 1e-9)
        mean_nu = ca.if_else(on_sum > 0.5, unit_mean, source_nu)
    else:
        mean_nu = source_nu
    out = [v.re for v in c.v] + [v.im for v in c.v] + unit_p + unit_q + unit_nu + [mean_nu]
    out += source_out[0] + source_out[1]
    out += [part for _, y in t.probes for part in (y.re, y.im)]
    output_names = (
        [f"{i}.v_d" for i in net.node_ids]
        + [f"{i}.v_q" for i in net.node_ids]
        + [f"{i}.p_pu" for i in units.ids]
        + [f"{i}.q_pu" for i in units.ids]
        + [f"{i}.nu" for i in units.ids]
        + ["nu"]
        + [f"{i}.p_pu" for i in net.sources.ids]
        + [f"{i}.q_pu" for i in net.sources.ids]
        + [f"{node}.inj_{part}" for node, _ in t.probes for part in ("d", "q")]
    )
    ode = ca.vertcat(*[t.rhs[name] for name in x.names])
    if c.stationary and not net.frequency_fixed:
        ode = ode / c.nu  # d/d(theta_1 / omega*) = d/dt / nu_1
    dae = {"x": x.vector(), "z": t.z.vector(), "p": t.par.vector(), "ode": ode}
    dae["alg"] = ca.vertcat(*alg) if alg else ca.SX(0, 1)
    inputs = [dae["x"], dae["z"], dae["p"]]
    if c.stationary:
        # The units' output currents, for the waveforms; a slack's voltage turns with time.
        for u in range(len(units.ids)):
            i_o = t.outflow[int(units.node[u])]
            out += [i_o.re, i_o.im]
        output_names += [f"{i}.i_o_{part}" for i in units.ids for part in ("d", "q")]
        inputs.append(c.time)
    outputs = ca.Function("outputs", inputs, [ca.vertcat(*out)])
    frozen, currents = _disconnection_sets(t, net)
    stationary = None
    if c.stationary:
        angles = [i for i, name in enumerate(x.names) if name.endswith(".delta") or name == "pll.theta"]
        stationary = StationaryParts(
            time=c.time,
            bridge=t.bridge.vector(),
            reference=ca.vertcat(*t.reference) if t.reference else ca.SX(0, 1),
            angle_states=np.array(angles, dtype=np.int64),
            clock_unit=None if net.frequency_fixed else units.ids[0],
        )
    return Model(
        net=net,
        dynamics=c.dyn,
        state_names=x.names,
        algebraic_names=t.z.names,
        parameter_names=t.par.names,
        p_nominal=np.array(t.nominal, dtype=float),
        dae=dae,
        outputs=outputs,
        output_names=output_names,
        invariants=_invariants(t, c),
        inductance_pu=np.array([t.inductance_of.get(name, 0.0) for name in x.names], dtype=float),
        node_kind=c.kinds,
        unit_states=frozen,
        unit_current_states=currents,
        stationary=stationary,
        probes=tuple(node for node, _ in t.probes),
    )


def _check_supported(case: Case, net: Network, study: str) -> None:
    refuse_unsupported(net, study)
    br = net.branches
    negative = np.flatnonzero(br.x_pu < 0.0)
    if len(negative):
        # A negative reactance (a series capacitor, a network equivalent) is not an inductor:
        # carried as a resistive branch it would divide by its resistance, often zero.
        k = int(negative[0])
        table, row = ("lines", br.ids[k]) if k < br.n_lines else ("dgs", br.element_ids[k])
        raise CaseError(
            f"the time-domain model takes series inductances; {br.ids[k]} has a negative reactance "
            f"(x_pu {br.x_pu[k]:.4g}, {len(negative)} such branches in all)",
            case.source,
            table,
            row,
            "x_pu",
        )
    seen: dict[int, str] = {}
    source_kinds = kinds.source_kinds(net.sources.kind)
    for src_id, node, kind in zip(net.sources.ids, net.sources.node, source_kinds, strict=True):
        if not kind.fixes_v:
            continue
        if int(node) in seen:
            raise CaseError(
                f"the time-domain model takes one {' or '.join(kinds.voltage_holders())} source per bus; "
                f"{seen[int(node)]} is already at {net.node_ids[node]}",
                case.source,
                "sources",
                src_id,
                "bus",
            )
        seen[int(node)] = src_id
    control_nodes: dict[int, str] = {}
    for dg_id, node in zip(net.units.ids, net.units.node, strict=True):
        if int(node) in control_nodes or int(node) in seen:
            other = control_nodes.get(int(node)) or seen[int(node)]
            raise CaseError(
                f"unit {dg_id} and {other} hold the voltage of the same node {net.node_ids[node]}: give the "
                "unit a feeder for the time-domain model",
                case.source,
                "dgs",
                dg_id,
                "feeder",
            )
        control_nodes[int(node)] = dg_id


def _units_with_feeder(case: Case) -> list[int]:
    return [u for u, dg in enumerate(case.dgs) if dg.get("feeder")]


def _node_kinds(case: Case, net: Network) -> list[str]:
    """source, capacitive, algebraic (Kirchhoff's law solvable for V) or inductive."""
    node_kinds: list[str] = []
    b_node = node_capacitance_pu(net)
    b_node[net.units.node] = 1.0
    source_kinds = kinds.source_kinds(net.sources.kind)
    fixed = {int(node) for node, kind in zip(net.sources.node, source_kinds, strict=True) if kind.fixes_v}
    br, il, pl = net.branches, net.impedance_loads, net.power_loads
    for k in range(net.n_node):
        if k in fixed:
            node_kinds.append("source")
            continue
        if b_node[k] > 0.0:
            node_kinds.append("capacitive")
            continue
        linear = (
            net.g_shunt_pu[k] != 0.0
            or net.b_shunt_pu[k] < 0.0
            or bool(np.any((il.node == k) & (il.x_pu == 0.0)))
            or bool(np.any(((br.f == k) | (br.t == k)) & (br.x_pu == 0.0)))
        )
        at = pl.node == k
        if linear or bool(np.any(np.hypot(pl.p_pu[at], pl.q_pu[at]) > 0.0)):
            node_kinds.append("algebraic")
        elif at.any():
            raise CaseError(
                f"bus {net.node_ids[k]}: its loads draw no power and only inductive branches meet there, which "
                "leaves its voltage undetermined in the time-domain model; give the bus a shunt (bs_kvar) "
                "or its lines a capacitance (c_uf)",
                case.source,
                "buses",
                net.node_ids[k],
            )
        else:
            node_kinds.append("inductive")
    return node_kinds
