"""The averaged time-domain model of a case: one semi-explicit DAE, built once in CasADi.

Everything is per unit with time in seconds, in one synchronous dq frame. The frame turns at
omega* when a slack source or the secondary control holds the frequency, else with the first
unit (the power flow's reference), whose angle is then zero by definition.

- Grid-forming units (Pogaku, Prodanovic, Green 2007; thesis Fig. 1.3, 1.11): low-pass
  filtered P and Q at the filter capacitor, P-omega and Q-V droop with the secondary inputs,
  voltage PI and current PI loops with decoupling and output-current feed-forward in the
  unit's own frame, an ideal averaged inverter, the LC filter.
- The secondary control: an SRF-PLL at the frequency-restoration bus feeding the frequency
  PI, one PI per voltage-restoration controller.
- The network: RL lines, feeders and RL loads are current states; a node with capacitance
  (filter, line or shunt) is a voltage state; any other node voltage is algebraic. Where a
  node has algebraic currents (power loads, resistive loads, pq sources) its equation is
  Kirchhoff's current law; where only inductive branches meet, the law is imposed on the
  currents' derivatives (its time derivative), which keeps the DAE of index one without a
  virtual element, and the law itself becomes an invariant that the integrator keeps.
- A pv source is an ideal voltage source at v_pu whose frequency follows a PI on its P; a
  slack is a stiff source at omega*; a pq source injects its power as a current.

Every equilibrium of this model is a solution of the power flow of the case: the
integrators of the voltage loops, of the secondary control and of the pv sources close
exactly the equations the power flow writes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from mgflow import devices, elements
from mgflow.case.model import Case
from mgflow.dynamics.complex_sx import ZERO, Cx
from mgflow.dynamics.parameters import Dynamics, compile_dynamics
from mgflow.errors import CaseError, ConvergenceError
from mgflow.network import (
    HIERARCHICAL,
    FloatArray,
    IntArray,
    Network,
    compile_network,
)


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


@dataclass(frozen=True)
class Invariant:
    """A linear combination of states that the model keeps constant (row of C)."""

    label: str
    columns: IntArray
    weights: FloatArray


@dataclass
class Model:
    """The compiled DAE x' = f(x, z, p), 0 = g(x, z, p) and what reading it needs."""

    net: Network
    dynamics: Dynamics
    state_names: list[str]
    algebraic_names: list[str]
    parameter_names: list[str]
    p_nominal: FloatArray
    dae: dict[str, Any]
    outputs: ca.Function  # (x, z, p) -> output vector, see output_names
    output_names: list[str]
    invariants: list[Invariant]  # conserved combinations (KCL at inductive nodes, secondary angle)
    inductance_pu: FloatArray  # per state: the series reactance of a current state (0 elsewhere)
    node_kind: list[str]  # per node: source, capacitive, algebraic, inductive
    unit_states: list[IntArray]  # per unit: the states frozen when it is disconnected
    unit_current_states: list[IntArray]  # per unit: the currents it forces to zero when disconnected
    _functions: dict[str, ca.Function] = field(default_factory=dict, repr=False)
    # what studies build from the model once and reuse (simulate's integrators)
    built: dict[tuple[Any, ...], Any] = field(default_factory=dict, repr=False, compare=False)

    @cached_property
    def state_index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.state_names)}

    @cached_property
    def algebraic_index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.algebraic_names)}

    @cached_property
    def parameter_index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.parameter_names)}

    @cached_property
    def output_index(self) -> dict[str, int]:
        return {name: i for i, name in enumerate(self.output_names)}

    @property
    def n_x(self) -> int:
        return len(self.state_names)

    @property
    def n_z(self) -> int:
        return len(self.algebraic_names)

    def function(self, name: str) -> ca.Function:
        """f, g and the blocks of their Jacobian as numeric functions of (x, z, p), built once."""
        if name not in self._functions:
            x, z, p = self.dae["x"], self.dae["z"], self.dae["p"]
            f, g = self.dae["ode"], self.dae["alg"]
            outputs = {
                "f": [f],
                "g": [g],
                "blocks": [ca.jacobian(f, x), ca.jacobian(f, z), ca.jacobian(g, x), ca.jacobian(g, z)],
                "gz": [ca.jacobian(g, z)],
            }
            self._functions[name] = ca.Function(f"dae_{name}", [x, z, p], outputs[name])
        return self._functions[name]

    def derivatives(self, x: FloatArray, z: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(f, g) at a point."""
        return (
            np.asarray(self.function("f")(x, z, p), dtype=float).ravel(),
            np.asarray(self.function("g")(x, z, p), dtype=float).ravel(),
        )

    def jacobian_blocks(
        self, x: FloatArray, z: FloatArray, p: FloatArray
    ) -> tuple[scipy.sparse.csc_matrix, scipy.sparse.csc_matrix, scipy.sparse.csc_matrix, scipy.sparse.csc_matrix]:
        """(f_x, f_z, g_x, g_z), sparse."""
        fx, fz, gx, gz = (_to_scipy(block) for block in self.function("blocks")(x, z, p))
        return fx, fz, gx, gz

    def solve_algebraic(self, x: FloatArray, z: FloatArray, p: FloatArray) -> FloatArray:
        """The algebraic variables consistent with x (Newton on g from z, until round-off)."""
        z = z.copy()
        if not self.n_z:
            return z
        g = self.derivatives(x, z, p)[1]
        for _ in range(30):
            if np.max(np.abs(g)) < 1e-14:
                break
            gz = _to_scipy(self.function("gz")(x, z, p))
            step = scipy.sparse.linalg.splu(gz).solve(g)
            trial = z - step
            g_trial = self.derivatives(x, trial, p)[1]
            if np.max(np.abs(g_trial)) >= np.max(np.abs(g)) and np.max(np.abs(step)) < 1e-12:
                break  # round-off: no further progress
            z, g = trial, g_trial
        if not np.all(np.isfinite(g)) or np.max(np.abs(g)) > 1e-9:
            raise ConvergenceError(
                f"the network's algebraic equations have no solution at this state (max |g| = {np.max(np.abs(g)):.2e})"
            )
        return z

    def with_droop(
        self, p: FloatArray, kp_rad_s_w: FloatArray, kq_v_var: FloatArray, v_set_pu: FloatArray
    ) -> FloatArray:
        """The parameters p with every unit's droop settings replaced."""
        p = p.copy()
        mp, nq = droop_slopes_pu(self.net, kp_rad_s_w, kq_v_var)
        index = self.parameter_index
        for u, unit_id in enumerate(self.net.units.ids):
            p[index[f"{unit_id}.mp_pu"]] = mp[u]
            p[index[f"{unit_id}.nq_pu"]] = nq[u]
            p[index[f"{unit_id}.v_set_pu"]] = v_set_pu[u]
        return p

    def invariant_matrix(self) -> FloatArray:
        c = np.zeros((len(self.invariants), self.n_x))
        for row, inv in enumerate(self.invariants):
            c[row, inv.columns] = inv.weights
        return c


def droop_slopes_pu(net: Network, kp_rad_s_w: FloatArray, kq_v_var: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(p.u. frequency per p.u. power, p.u. voltage per p.u. reactive power): the inverses of
    the power-flow gains of ``mgflow.devices``."""
    g_f = devices.frequency_gain_pu(kp_rad_s_w, net.omega_nom_rad_s, net.s_base_va)
    g_q = devices.voltage_gain_pu(kq_v_var, net.units.v_base_v, net.s_base_va)
    return np.asarray(1.0 / g_f, dtype=float), np.asarray(1.0 / g_q, dtype=float)


def _to_scipy(matrix: ca.DM) -> scipy.sparse.csc_matrix:
    colind, row = matrix.sparsity().get_ccs()
    return scipy.sparse.csc_matrix((np.array(matrix.nonzeros(), dtype=float), row, colind), shape=matrix.shape)


def _check_supported(case: Case, net: Network) -> None:
    seen: dict[int, str] = {}
    for src_id, node, kind in zip(net.sources.ids, net.sources.node, net.sources.kind, strict=True):
        if kind == "pq":
            continue
        if int(node) in seen:
            raise CaseError(
                f"the time-domain model takes one slack or pv source per bus; {seen[int(node)]} is already "
                f"at {net.node_ids[node]}",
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


def _node_capacitance(net: Network) -> FloatArray:
    """Susceptance at f* of every node's capacitors: lines (half each end), shunts, filters."""
    br = net.branches
    half = 0.5 * br.b_pu
    ends = np.bincount(br.f, weights=half, minlength=net.n_node) + np.bincount(br.t, weights=half, minlength=net.n_node)
    return np.asarray(ends + np.maximum(net.b_shunt_pu, 0.0), dtype=float)


def build_model(case: Case, net: Network | None = None) -> Model:
    """The averaged model of ``case`` (optionally on its already compiled network)."""
    return _Builder(case, net if net is not None else compile_network(case)).model()


class _Builder:
    """Writes the model's equations, one group of elements per method, into shared tables:
    the states and their derivatives, each node's voltage, the current leaving it and the
    current the units inject into it."""

    def __init__(self, case: Case, net: Network) -> None:
        self.case, self.net = case, net
        self.dyn = compile_dynamics(net)
        _check_supported(case, net)
        self.omega = net.omega_nom_rad_s
        self.x, self.z, self.par = _Symbols("x"), _Symbols("z"), _Symbols("p")
        self.rhs: dict[str, Any] = {}
        self.nominal: list[float] = []
        self.kinds = _node_kinds(case, net)
        self.b_node = _node_capacitance(net)
        self.b_node[net.units.node] += self.dyn.units.b_f_pu
        n = net.n_node
        self.outflow: list[Cx] = [ZERO] * n
        self.injection: list[Cx] = [ZERO] * n
        # Per node, the current states that leave it: (column of the .d state, its coefficient
        # in the current leaving, d(state)/dt).
        self.leaving: dict[int, list[tuple[int, complex, Cx]]] = {k: [] for k in range(n)}
        self.inductance_of: dict[str, float] = {}
        self.u_w: Any = 0.0
        self.u_v: list[Any] = []

    def parameter(self, name: str, value: float) -> Any:
        self.nominal.append(float(value))
        return self.par.add(name)

    def set_rhs(self, name: str, value: Cx | Any) -> None:
        if isinstance(value, Cx):
            self.rhs[f"{name}.d"], self.rhs[f"{name}.q"] = value.re, value.im
        else:
            self.rhs[name] = value

    def current_state(self, name: str, reactance_pu: float) -> Cx:
        self.inductance_of[f"{name}.d"] = self.inductance_of[f"{name}.q"] = reactance_pu
        return self.x.add_complex(name)

    def model(self) -> Model:
        self.parameters()
        self.node_voltages()
        self.unit_states()
        self.secondary()
        self.frame = 1.0 if self.net.frequency_fixed else self.unit_nu(0)
        self.branches()
        self.impedance_loads()
        self.power_loads()
        self.pq_sources()
        self.shunts()
        unit_out = self.units()
        source_out = self.stiff_sources()
        alg = self.node_equations()
        return self.assemble(alg, unit_out, source_out)

    def parameters(self) -> None:
        """What events and studies change without rebuilding."""
        net = self.net
        units, pl, il = net.units, net.power_loads, net.impedance_loads
        self.load_p = [self.parameter(f"{i}.p_pu", v) for i, v in zip(pl.ids, pl.p_pu, strict=True)]
        self.load_q = [self.parameter(f"{i}.q_pu", v) for i, v in zip(pl.ids, pl.q_pu, strict=True)]
        self.imp_scale = [self.parameter(f"{i}.scale", 1.0) for i in il.ids]
        mp, nq = droop_slopes_pu(net, units.kp_rad_s_w, units.kq_v_var)
        self.unit_on = [self.parameter(f"{i}.connected", 1.0) for i in units.ids]
        self.unit_mp = [self.parameter(f"{i}.mp_pu", v) for i, v in zip(units.ids, mp, strict=True)]
        self.unit_nq = [self.parameter(f"{i}.nq_pu", v) for i, v in zip(units.ids, nq, strict=True)]
        self.unit_vset = [self.parameter(f"{i}.v_set_pu", v) for i, v in zip(units.ids, units.v_set_pu, strict=True)]
        self.sec_on = self.parameter("secondary.on", 1.0) if net.secondary is not None else 0.0

    def node_voltages(self) -> None:
        net, src = self.net, self.net.sources
        src_at = {int(node): k for k, node in enumerate(src.node) if src.kind[k] != "pq"}
        self.v: list[Cx] = []
        for k, node_id in enumerate(net.node_ids):
            if self.kinds[k] == "source":
                s = src_at[k]
                if src.kind[s] == "slack":
                    self.v.append(Cx.of(src.v_pu[s] * np.exp(1j * src.angle_rad[s])))
                else:
                    delta = self.x.add(f"{src.ids[s]}.delta")
                    self.v.append(Cx(src.v_pu[s] * ca.cos(delta), src.v_pu[s] * ca.sin(delta)))
            elif self.kinds[k] == "capacitive":
                self.v.append(self.x.add_complex(f"{node_id}.v"))
            else:
                self.v.append(self.z.add_complex(f"{node_id}.v"))

    def unit_states(self) -> None:
        """The first unit of a droop island turns with the frame: its angle is zero."""
        frame_unit = not self.net.frequency_fixed
        self.unit_x: list[dict[str, Any]] = []
        for u, dg_id in enumerate(self.net.units.ids):
            x = self.x
            self.unit_x.append(
                {
                    "delta": 0.0 if (frame_unit and u == 0) else x.add(f"{dg_id}.delta"),
                    "p": x.add(f"{dg_id}.p_pu"),
                    "q": x.add(f"{dg_id}.q_pu"),
                    "phi": x.add_complex(f"{dg_id}.phi"),
                    "gamma": x.add_complex(f"{dg_id}.gamma"),
                    "il": self.current_state(f"{dg_id}.i_l", float(self.dyn.units.x_f_pu[u])),
                }
            )

    def unit_nu(self, u: int) -> Any:
        """The unit's frequency (p.u.): droop plus the frequency restoration (eq. 1.9)."""
        units = self.net.units
        nu = devices.droop_frequency_pu(self.unit_x[u]["p"], units.p_set_pu[u], self.unit_mp[u])
        if units.control[u] == HIERARCHICAL:
            nu = nu + self.u_w / self.omega
        return nu

    def secondary(self) -> None:
        """The SRF-PLL at the frequency-restoration bus and the restoration PIs (eq. 1.7-1.8);
        the frame turns at omega* here."""
        sec, dyn, omega = self.net.secondary, self.dyn, self.omega
        if sec is None:
            return
        x = self.x
        theta, eta, xi_w = x.add("pll.theta"), x.add("pll.eta"), x.add("secondary.xi_w")
        vm = self.v[sec.node]
        v_q = vm.im * ca.cos(theta) - vm.re * ca.sin(theta)
        omega_pll = omega + dyn.pll_kp * v_q + dyn.pll_ki * eta
        self.set_rhs("pll.theta", omega_pll - omega)
        self.set_rhs("pll.eta", v_q)
        self.set_rhs("secondary.xi_w", self.sec_on * (omega - omega_pll))
        self.u_w = self.sec_on * (dyn.kp_w * (omega - omega_pll) + sec.ki * xi_w)
        for c, bus in enumerate(sec.restore_ids):
            xi_v = x.add(f"secondary.xi_v.{bus}")
            err = sec.v_ref_pu[c] - self.v[sec.restore_node[c]].abs()
            self.set_rhs(f"secondary.xi_v.{bus}", self.sec_on * err)
            self.u_v.append(self.sec_on * (dyn.kp_v[c] * err + dyn.ki_v[c] * xi_v))

    def inductor(self, i: Cx, drive: Cx, r_pu: float, x_pu: float) -> Cx:
        """di/dt of an RL branch driven by ``drive``: L di/dt = drive - Z(frame) i, the
        element's impedance at the frame's speed (its steady state is the phasor law)."""
        z = Cx(*elements.series_impedance(r_pu, x_pu, self.frame))
        return (drive - i * z) * (self.omega / x_pu)

    def branches(self) -> None:
        """Lines and feeders (MATPOWER's model: the tap at the from end)."""
        br, v = self.net.branches, self.v
        feeder_unit = {br.n_lines + k: u for k, u in enumerate(_units_with_feeder(self.case))}
        for b in range(len(br.ids)):
            f, t = int(br.f[b]), int(br.t[b])
            tap = complex(br.tap[b])
            drive = v[f] * (1.0 / tap) - v[t]
            on = self.unit_on[feeder_unit[b]] if b in feeder_unit else 1.0
            if br.x_pu[b] > 0.0:
                i = self.current_state(f"{br.ids[b]}.i", float(br.x_pu[b]))
                di = self.inductor(i, drive, float(br.r_pu[b]), float(br.x_pu[b])) * on
                self.set_rhs(f"{br.ids[b]}.i", di)
                column = len(self.x.names) - 2
                self.leaving[f].append((column, 1.0 / tap.conjugate(), di))
                self.leaving[t].append((column, -1.0, di))
            else:
                i = drive * (on / br.r_pu[b])
            self.outflow[f] = self.outflow[f] + i * (1.0 / tap.conjugate())
            self.outflow[t] = self.outflow[t] - i

    def impedance_loads(self) -> None:
        il = self.net.impedance_loads
        for k, load_id in enumerate(il.ids):
            node = int(il.node[k])
            s = self.imp_scale[k]
            if il.x_pu[k] > 0.0:
                i = self.current_state(f"{load_id}.i", float(il.x_pu[k]))
                # The admittance scaled by s: drive s v through r and x.
                di = self.inductor(i, self.v[node] * s, float(il.r_pu[k]), float(il.x_pu[k]))
                self.set_rhs(f"{load_id}.i", di)
                self.leaving[node].append((len(self.x.names) - 2, 1.0, di))
            else:
                i = self.v[node] * (s / il.r_pu[k])
            self.outflow[node] = self.outflow[node] + i

    def power_loads(self) -> None:
        """An admittance that follows the power with a lag, so that a power load acts as an
        impedance to fast changes (a constant-power load fed through inductors alone is
        unstable) and draws exactly its power in steady state."""
        pl = self.net.power_loads
        for k, load_id in enumerate(pl.ids):
            node = int(pl.node[k])
            v = self.v[node]
            p_load, q_load = devices.power_load_pu(
                v.abs(), self.frame, self.load_p[k], self.load_q[k], pl.alpha[k], pl.beta[k], pl.kpf[k], pl.kqf[k]
            )
            y = Cx(self.x.add(f"{load_id}.g_pu"), self.x.add(f"{load_id}.b_pu"))
            scale = 1.0 / v.abs2()
            tau = self.dyn.load_time_constant_s[k]
            self.set_rhs(f"{load_id}.g_pu", (p_load * scale - y.re) / tau)
            self.set_rhs(f"{load_id}.b_pu", (-q_load * scale - y.im) / tau)
            self.outflow[node] = self.outflow[node] + v * y

    def pq_sources(self) -> None:
        """A grid-feeding inverter: a current source whose current follows conj(S / V) with a
        lag (as an admittance it would be a negative resistance)."""
        src = self.net.sources
        for s_k, src_id in enumerate(src.ids):
            if src.kind[s_k] != "pq":
                continue
            node = int(src.node[s_k])
            i = self.x.add_complex(f"{src_id}.i")
            target = _power_current(self.v[node], src.p_pu[s_k], src.q_pu[s_k])
            di = (target - i) * (1.0 / self.dyn.source_time_constant_s[s_k])
            self.set_rhs(f"{src_id}.i", di)
            self.leaving[node].append((len(self.x.names) - 2, -1.0, di))
            self.outflow[node] = self.outflow[node] - i

    def shunts(self) -> None:
        """Bus conductances and reactors; capacitors are node states, except at a stiff source,
        which carries them quasi-statically."""
        net = self.net
        for k in range(net.n_node):
            b = min(net.b_shunt_pu[k], 0.0) + (self.b_node[k] if self.kinds[k] == "source" else 0.0)
            if net.g_shunt_pu[k] != 0 or b != 0:
                y = Cx(*elements.shunt_admittance(float(net.g_shunt_pu[k]), b, self.frame))
                self.outflow[k] = self.outflow[k] + self.v[k] * y

    def units(self) -> tuple[list[Any], list[Any], list[Any]]:
        """Each unit in its own frame: power filter, droop, voltage and current PI loops with
        decoupling and feed-forward, averaged inverter, filter inductor (Pogaku et al. 2007)."""
        units, ud, omega = self.net.units, self.dyn.units, self.omega
        p_out, q_out, nu_out = [], [], []
        for u, dg_id in enumerate(units.ids):
            own, on = self.unit_x[u], self.unit_on[u]
            node = int(units.node[u])
            delta = own["delta"]
            v_o = self.v[node].rotated(-delta)
            i_o = self.outflow[node].rotated(-delta)
            p_meas, q_meas = self.v[node].power_with(self.outflow[node])
            nu_u = self.unit_nu(u)
            p_out.append(p_meas)
            q_out.append(q_meas)
            nu_out.append(nu_u)
            restoring = units.control[u] == HIERARCHICAL and units.controller[u] >= 0
            u_v = self.u_v[units.controller[u]] if restoring else 0.0
            v_ref = devices.droop_voltage_reference_pu(
                own["q"], self.unit_vset[u], units.q_set_pu[u], self.unit_nq[u], u_v
            )
            if not isinstance(delta, float):
                self.set_rhs(f"{dg_id}.delta", on * omega * (nu_u - self.frame))
            self.set_rhs(f"{dg_id}.p_pu", on * ud.power_filter_rad_s[u] * (p_meas - own["p"]))
            self.set_rhs(f"{dg_id}.q_pu", on * ud.power_filter_rad_s[u] * (q_meas - own["q"]))
            e_v = Cx(v_ref - v_o.re, -v_o.im)
            self.set_rhs(f"{dg_id}.phi", e_v * on)
            il_ref = i_o * ud.kff[u] + v_o.j() * ud.b_f_pu[u] + e_v * ud.kpv_pu[u] + own["phi"] * ud.kiv_pu_s[u]
            e_i = il_ref - own["il"]
            self.set_rhs(f"{dg_id}.gamma", e_i * on)
            v_inv = own["il"].j() * ud.x_f_pu[u] + e_i * ud.kpc_pu[u] + own["gamma"] * ud.kic_pu_s[u]
            drive = v_inv - v_o - own["il"] * ud.r_f_pu[u]
            di_l = drive * (omega / ud.x_f_pu[u]) - own["il"].j() * (nu_u * omega)  # in the unit's frame
            self.set_rhs(f"{dg_id}.i_l", di_l * on)
            self.injection[node] = self.injection[node] + own["il"].rotated(delta) * on
        return p_out, q_out, nu_out

    def stiff_sources(self) -> tuple[list[Any], list[Any], list[Any]]:
        """The power of every source, and the frequency (p.u.) of each slack and pv source;
        a pv source's frequency follows a PI on its P."""
        src, dyn, omega = self.net.sources, self.dyn, self.omega
        p_out: list[Any] = []
        q_out: list[Any] = []
        nu_out: list[Any] = []
        for s_k, src_id in enumerate(src.ids):
            node = int(src.node[s_k])
            if src.kind[s_k] == "pq":
                p_out.append(src.p_pu[s_k])
                q_out.append(src.q_pu[s_k])
                continue
            p_s, q_s = self.v[node].power_with(self.outflow[node])
            p_out.append(p_s)
            q_out.append(q_s)
            nu_out.append(ca.SX(1.0))
            if src.kind[s_k] == "pv":
                xi_s = self.x.add(f"{src_id}.xi")
                error = src.p_pu[s_k] - p_s
                omega_s = omega + dyn.source_kp[s_k] * error + dyn.source_ki[s_k] * xi_s
                self.set_rhs(f"{src_id}.delta", omega_s - omega * self.frame)
                self.set_rhs(f"{src_id}.xi", error)
                nu_out[-1] = omega_s / omega
        return p_out, q_out, nu_out

    def node_equations(self) -> list[Any]:
        """Capacitor voltages as states; Kirchhoff's law where the node has algebraic
        currents; its derivative where only current states meet."""
        net, omega = self.net, self.omega
        alg: list[Any] = []
        unit_at = {int(node): u for u, node in enumerate(net.units.node)}
        for k, node_id in enumerate(net.node_ids):
            kind = self.kinds[k]
            if kind == "capacitive":
                net_current = self.injection[k] - self.outflow[k]
                # C dv/dt = i - Y_C(frame) v: the capacitor's admittance at the frame's speed
                y_c = Cx(*elements.shunt_admittance(0.0, self.b_node[k], self.frame))
                dv = (net_current - self.v[k] * y_c) * (omega / self.b_node[k])
                # The filter capacitor of a disconnected unit (behind its feeder) is frozen too.
                on = self.unit_on[unit_at[k]] if k >= net.n_bus and k in unit_at else 1.0
                self.set_rhs(f"{node_id}.v", dv * on)
            elif kind == "algebraic":
                alg += [self.outflow[k].re, self.outflow[k].im]
            elif kind == "inductive":
                total = ZERO
                for _, coefficient, di in self.leaving[k]:
                    total = total + di * coefficient
                alg += [total.re, total.im]
        return alg

    def invariants(self) -> list[Invariant]:
        net, index = self.net, self.x.index()
        found = []
        for k, node_id in enumerate(net.node_ids):
            if self.kinds[k] != "inductive":
                continue
            cols = np.array([c for c, _, _ in self.leaving[k]], dtype=np.int64)
            coef = np.array([w for _, w, _ in self.leaving[k]], dtype=complex)
            both = np.concatenate([cols, cols + 1])
            # Re(sum a i) = sum Re(a) i_d - Im(a) i_q ; Im(sum a i) = sum Im(a) i_d + Re(a) i_q
            found.append(Invariant(f"KCL {node_id} d", both, np.concatenate([coef.real, -coef.imag])))
            found.append(Invariant(f"KCL {node_id} q", both, np.concatenate([coef.imag, coef.real])))
        if net.secondary is not None:
            columns = np.array([index["secondary.xi_w"], index["pll.theta"]], dtype=np.int64)
            found.append(Invariant("secondary angle reference", columns, np.array([1.0, 1.0])))
        return found

    def disconnection_sets(self) -> tuple[list[IntArray], list[IntArray]]:
        """Per unit, the states frozen when it is disconnected and the currents set to zero."""
        net, index = self.net, self.x.index()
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

    def assemble(
        self,
        alg: list[Any],
        unit_out: tuple[list[Any], list[Any], list[Any]],
        source_out: tuple[list[Any], list[Any], list[Any]],
    ) -> Model:
        net, x, units = self.net, self.x, self.net.units
        unit_p, unit_q, unit_nu = unit_out
        # The system frequency: the mean of the connected units'; once every unit is off,
        # that of the slack and pv sources that hold the network.
        source_nu = sum(source_out[2]) / len(source_out[2]) if source_out[2] else ca.SX(1.0)
        if units.ids:
            on_sum = sum(self.unit_on)
            unit_mean = sum(on * nu for on, nu in zip(self.unit_on, unit_nu, strict=True)) / ca.fmax(on_sum, 1e-9)
            mean_nu = ca.if_else(on_sum > 0.5, unit_mean, source_nu)
        else:
            mean_nu = source_nu
        out = [c.re for c in self.v] + [c.im for c in self.v] + unit_p + unit_q + unit_nu + [mean_nu]
        out += source_out[0] + source_out[1]
        output_names = (
            [f"{i}.v_d" for i in net.node_ids]
            + [f"{i}.v_q" for i in net.node_ids]
            + [f"{i}.p_pu" for i in units.ids]
            + [f"{i}.q_pu" for i in units.ids]
            + [f"{i}.nu" for i in units.ids]
            + ["nu"]
            + [f"{i}.p_pu" for i in net.sources.ids]
            + [f"{i}.q_pu" for i in net.sources.ids]
        )
        ode = ca.vertcat(*[self.rhs[name] for name in x.names])
        dae = {"x": x.vector(), "z": self.z.vector(), "p": self.par.vector(), "ode": ode}
        dae["alg"] = ca.vertcat(*alg) if alg else ca.SX(0, 1)
        outputs = ca.Function("outputs", [dae["x"], dae["z"], dae["p"]], [ca.vertcat(*out)])
        frozen, currents = self.disconnection_sets()
        return Model(
            net=net,
            dynamics=self.dyn,
            state_names=x.names,
            algebraic_names=self.z.names,
            parameter_names=self.par.names,
            p_nominal=np.array(self.nominal, dtype=float),
            dae=dae,
            outputs=outputs,
            output_names=output_names,
            invariants=self.invariants(),
            inductance_pu=np.array([self.inductance_of.get(name, 0.0) for name in x.names], dtype=float),
            node_kind=self.kinds,
            unit_states=frozen,
            unit_current_states=currents,
        )


def _units_with_feeder(case: Case) -> list[int]:
    return [u for u, dg in enumerate(case.dgs) if dg.get("feeder")]


def _power_current(v: Cx, p: Any, q: Any) -> Cx:
    """The current that carries P + jQ at voltage v (``mgflow.elements.power_current``)."""
    return Cx(*elements.power_current(v.re, v.im, p, q))


def _node_kinds(case: Case, net: Network) -> list[str]:
    """source, capacitive, algebraic (Kirchhoff's law solvable for V) or inductive."""
    kinds = []
    b_node = _node_capacitance(net)
    b_node[net.units.node] = 1.0
    fixed = {int(node) for node, kind in zip(net.sources.node, net.sources.kind, strict=True) if kind != "pq"}
    br, il, pl = net.branches, net.impedance_loads, net.power_loads
    for k in range(net.n_node):
        if k in fixed:
            kinds.append("source")
            continue
        if b_node[k] > 0.0:
            kinds.append("capacitive")
            continue
        linear = (
            net.g_shunt_pu[k] != 0.0
            or net.b_shunt_pu[k] < 0.0
            or bool(np.any((il.node == k) & (il.x_pu == 0.0)))
            or bool(np.any(((br.f == k) | (br.t == k)) & (br.x_pu == 0.0)))
        )
        at = pl.node == k
        if linear or bool(np.any(np.hypot(pl.p_pu[at], pl.q_pu[at]) > 0.0)):
            kinds.append("algebraic")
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
            kinds.append("inductive")
    return kinds


# The model's derivatives scale the power mismatch by up to omega* / x of a filter (~1e4),
# so an equilibrium start wants the power flow near round-off; where large droop gains make
# 1e-12 unreachable, 1e-10 is taken.
