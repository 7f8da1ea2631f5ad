"""Unknowns, mismatch equations and analytic sparse Jacobian of the extended power flow.

State: angle and magnitude of every node, nu = omega / omega*, and u_v of every
voltage-restoration controller. Which of them are unknown follows the case:

- a slack source fixes its node's |V| and angle and holds nu = 1 (stiff grid);
- a pv source fixes its node's |V|;
- with hierarchical units the secondary frequency control holds nu = 1 and no angle is
  fixed: the frequency restoration (eq. 2.39) sets the angle reference;
- otherwise (droop units only) nu is unknown and the angle of the first droop unit's node
  is fixed at 0 (eq. 2.33).

Equations: the active-power balance of every node without a slack, the reactive-power
balance of every node without a fixed |V|, and |V| = v_ref at every restored bus (which
determines that controller's u_v, eq. 2.40-2.41). Mismatch = network injection + loads -
generation, in per unit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from mgflow import devices, kinds
from mgflow.kinds.unit_base import DELTA_M, NU, q_derivative, q_law
from mgflow.network import Admittance, ComplexArray, FloatArray, IntArray, Network
from mgflow.network import accumulate as _accumulate
from mgflow.pf.linear import graph_order


@dataclass
class State:
    theta_rad: FloatArray
    vm_pu: FloatArray
    nu: float
    u_v_pu: FloatArray
    # What the residual, the Jacobian and the report share at this state, computed once
    # (a state is not changed after it is evaluated; copy() starts afresh).
    _derived: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def copy(self) -> State:
        return State(self.theta_rad.copy(), self.vm_pu.copy(), self.nu, self.u_v_pu.copy())

    def derived(self, key: str, compute: Callable[[State], Any]) -> Any:
        """``compute(self)``, once per state."""
        if key not in self._derived:
            self._derived[key] = compute(self)
        return self._derived[key]


@dataclass(frozen=True)
class UnknownLayout:
    theta: IntArray  # nodes whose angle is unknown
    vm: IntArray  # nodes whose magnitude is unknown
    has_nu: bool
    n_uv: int
    p_rows: IntArray  # nodes with an active-power equation
    q_rows: IntArray  # nodes with a reactive-power equation
    restore: IntArray  # restored nodes, one equation each

    @property
    def size(self) -> int:
        return len(self.theta) + len(self.vm) + int(self.has_nu) + self.n_uv


def _layout(net: Network) -> UnknownLayout:
    roles = net.roles
    n_uv = 0 if net.secondary is None else len(net.secondary.restore_node)
    return UnknownLayout(
        theta=np.flatnonzero(roles.free_angle),
        vm=np.flatnonzero(~roles.fixed_v),
        has_nu=not net.frequency_fixed,
        n_uv=n_uv,
        p_rows=np.flatnonzero(~roles.slack),
        q_rows=np.flatnonzero(~roles.fixed_v),
        restore=np.zeros(0, dtype=np.int64) if net.secondary is None else net.secondary.restore_node,
    )


class Formulation:
    """The power-flow equations of one compiled network."""

    def __init__(self, net: Network) -> None:
        self.net = net
        self.layout = _layout(net)
        self.admittance = Admittance(net)
        units = net.units
        s_base = net.s_base_va
        self.g_f = devices.frequency_gain_pu(units.kp_rad_s_w, net.omega_nom_rad_s, s_base)
        ki = net.secondary.ki if net.secondary else 0.0
        self.g_q = devices.voltage_gain_pu(units.kq_v_var, units.v_base_v, s_base)
        self._m = net.secondary.node if net.secondary else 0
        self._angle0 = net.secondary.angle0_rad if net.secondary else 0.0
        # The unit kinds of the case (mgflow.kinds.UNIT_KINDS): which units, and each one's gain.
        present = [kind for kind in kinds.UNIT_KINDS.values() if (units.control == kind.code).any()]
        self._unit_kinds = [
            (kind, units.control == kind.code, kind.gain(units.kp_rad_s_w, net.omega_nom_rad_s, ki, s_base))
            for kind in present or [kinds.UNIT_CODES[0]]
        ]
        # Each unit's P law reads nu or delta_m; its dP/d(that unknown), by its kind's written
        # derivative (the laws are linear in their unknowns: constant; a kind whose law is not
        # evaluates it per state instead).
        self._unit_reads_angle = self._unit_select(lambda kind, gain: np.full(len(units.ids), kind.variable == DELTA_M))
        dp_dx = self._unit_select(lambda kind, gain: kind.p_derivative(1.0, 1.0, units.p_set_pu, gain))
        self._unit_dp_dangle = -dp_dx[self._unit_reads_angle]
        n = net.n_node
        p_fixed, q_fixed = kinds.source_injections(net.sources)
        self.fixed_injection_pu = _accumulate(net.sources.node, p_fixed + 1j * q_fixed, n)
        self._restore_ref = net.secondary.v_ref_pu if net.secondary else np.zeros(0)
        n_th, n_vm = len(self.layout.theta), len(self.layout.vm)
        self._slices = (slice(0, n_th), slice(n_th, n_th + n_vm))
        # Restoration rows: d|V_k|/d|V| picks the restored node's magnitude column.
        vm_col = np.full(n, -1)
        vm_col[self.layout.vm] = np.arange(n_vm)
        self._restore_cols = vm_col[self.layout.restore]
        self.pattern = JacobianPattern(self)
        self._load_and_unit_nodes = np.concatenate([net.power_loads.node, units.node])
        self.p_load_pu = net.power_loads.p_pu
        self.q_load_pu = net.power_loads.q_pu
        self._load_laws = kinds.LoadLaws(net.power_loads)
        # The units' share of the Jacobian is constant (mismatch = ... - generation: -dGen).
        dq_dv, dq_du = q_derivative(self.g_q)
        self._unit_dvm = _accumulate(units.node, 1j * -dq_dv, n)
        reads_nu = ~self._unit_reads_angle
        self._unit_dnu = _accumulate(units.node[reads_nu], (-dp_dx[reads_nu]).astype(complex), n)
        self._unit_dq_du = -dq_du[units.controller >= 0]
        self._order: tuple[IntArray, IntArray] | None = None

    def scale_loads(self, power: FloatArray, impedance: FloatArray) -> None:
        """Every load's power at a given voltage and frequency times a factor: ``power`` for
        the power loads, ``impedance`` for the impedance loads (thesis eq. 2.48-2.49: the
        power factor stays). Factors apply to the case's values, not cumulatively."""
        pl = self.net.power_loads
        self.p_load_pu = pl.p_pu * power
        self.q_load_pu = pl.q_pu * power
        self.admittance.scale_impedance_loads(impedance)

    # ---- state <-> unknown vector -------------------------------------------------
    def initial_state(self) -> State:
        """Flat start: |V| = 1 (fixed values where fixed), angles 0 or angle0, nu = 1."""
        net = self.net
        roles = net.roles
        if roles.slack.any():
            theta0 = float(np.mean(roles.theta_rad[roles.slack]))
        else:
            theta0 = self._angle0 if net.secondary is not None else 0.0
        theta = np.where(roles.slack, roles.theta_rad, theta0)
        return State(theta, roles.vm_pu.copy(), 1.0, np.zeros(self.layout.n_uv))

    def pack(self, state: State) -> FloatArray:
        lay = self.layout
        parts = [state.theta_rad[lay.theta], state.vm_pu[lay.vm]]
        if lay.has_nu:
            parts.append(np.array([state.nu]))
        parts.append(state.u_v_pu)
        return np.concatenate(parts)

    def unpack(self, x: FloatArray, like: State) -> State:
        lay = self.layout
        state = like.copy()
        th, vm = self._slices
        state.theta_rad[lay.theta] = x[th]
        state.vm_pu[lay.vm] = x[vm]
        pos = vm.stop
        if lay.has_nu:
            state.nu = float(x[pos])
            pos += 1
        state.u_v_pu = x[pos : pos + lay.n_uv].copy()
        return state

    # ---- device injections ----------------------------------------------------------
    def unit_injection(self, state: State) -> tuple[FloatArray, FloatArray]:
        """(P, Q) in p.u. of every grid-forming unit."""
        injection: tuple[FloatArray, FloatArray] = state.derived("units", self._unit_injection)
        return injection

    def _unit_select(self, value: Callable[[Any, Any], Any]) -> Any:
        """Each unit's entry of ``value(kind, gain)``, evaluated per kind of the case."""
        selected = None
        for kind, rows, gain in self._unit_kinds:
            part = value(kind, gain)
            selected = part if selected is None else np.where(rows, part, selected)
        return selected

    def _unit_injection(self, state: State) -> tuple[FloatArray, FloatArray]:
        units = self.net.units
        unknowns = {NU: (state.nu, 1.0), DELTA_M: (state.theta_rad[self._m], self._angle0)}
        p = self._unit_select(lambda kind, gain: kind.p_law(*unknowns[kind.variable], units.p_set_pu, gain))
        # u_v of each unit's controller; a unit in none takes the appended 0.
        u = np.append(state.u_v_pu, 0.0)[units.controller]
        q = q_law(state.vm_pu[units.node], units.v_set_pu, u, units.q_set_pu, self.g_q)
        return p, q

    def power_loads(self, state: State) -> tuple[FloatArray, FloatArray]:
        """(P, Q) in p.u. drawn by every power load."""
        drawn: tuple[FloatArray, FloatArray] = state.derived("loads", self._power_loads)
        return drawn

    def _power_loads(self, state: State) -> tuple[FloatArray, FloatArray]:
        pl = self.net.power_loads
        v = state.vm_pu[pl.node]
        return self._load_laws.powers(v, state.nu, self.p_load_pu, self.q_load_pu)

    # ---- equations ------------------------------------------------------------------
    def _voltages_and_currents(self, state: State) -> tuple[ComplexArray, ComplexArray]:
        network: tuple[ComplexArray, ComplexArray] = state.derived("network", self._network)
        return network

    def _network(self, state: State) -> tuple[ComplexArray, ComplexArray]:
        v = state.vm_pu * np.exp(1j * state.theta_rad)
        return v, self.admittance.at(state.nu) @ v

    def _complex_mismatch(self, state: State) -> tuple[ComplexArray, ComplexArray, ComplexArray]:
        n = self.net.n_node
        v, current = self._voltages_and_currents(state)
        s_net = v * current.conj()
        p_load, q_load = self.power_loads(state)
        p_dg, q_dg = self.unit_injection(state)
        # Loads draw, units inject: one accumulation over both.
        devices_s = _accumulate(self._load_and_unit_nodes, np.concatenate([p_load + 1j * q_load, -p_dg - 1j * q_dg]), n)
        return s_net + devices_s - self.fixed_injection_pu, v, current

    def residual(self, state: State) -> FloatArray:
        mismatch, _, _ = self._complex_mismatch(state)
        return self._stack(mismatch, state)

    def _stack(self, mismatch: ComplexArray, state: State) -> FloatArray:
        lay = self.layout
        return np.concatenate(
            [mismatch.real[lay.p_rows], mismatch.imag[lay.q_rows], state.vm_pu[lay.restore] - self._restore_ref]
        )

    def jacobian(self, state: State) -> sp.csc_array:
        """The analytic Jacobian as a sparse matrix."""
        return self.pattern.to_sparse(self.jacobian_values(state))

    def jacobian_values(self, state: State) -> FloatArray:
        """The analytic Jacobian's entries, in the order of its fixed pattern (JacobianPattern)."""
        net = self.net
        n = net.n_node
        y = self.admittance.at(state.nu)
        v, current = self._voltages_and_currents(state)
        rows, cols = self.admittance.pattern_rows, self.admittance.pattern_cols
        diag = self.admittance.diagonal_slot

        # Network part, MATPOWER's dSbus_dV in polar form, entry by entry on Y's pattern:
        #   dS/dtheta = j diag(V) conj(diag(I) - Y diag(V)),
        #   dS/d|V|   = diag(V) conj(Y diag(V/|V|)) + conj(diag(I)) diag(V/|V|).
        a = v[rows] * (y.data * v[cols]).conj()
        ds_dth = -1j * a
        ds_dvm = a / state.vm_pu[cols]
        ds_dth[diag] += 1j * v * current.conj()
        ds_dvm[diag] += current.conj() * v / state.vm_pu
        has_nu = self.layout.has_nu
        ds_dnu = v * (self.admittance.derivative_at(state.nu) @ v).conj() if has_nu else np.zeros(n, dtype=complex)

        # Loads and units on the diagonal; mismatch = ... - generation, so a unit's gain
        # enters with the sign of -dGen.
        pl = net.power_loads
        dp_dv, dq_dv, dp_dnu, dq_dnu = self._load_laws.derivatives(
            state.vm_pu[pl.node], state.nu, self.p_load_pu, self.q_load_pu
        )
        ds_dvm[diag] += _accumulate(pl.node, dp_dv + 1j * dq_dv, n) + self._unit_dvm
        if has_nu:
            ds_dnu += _accumulate(pl.node, dp_dnu + 1j * dq_dnu, n) + self._unit_dnu
        return self.pattern.values(ds_dth, ds_dvm, ds_dnu, self._unit_dp_dangle, self._unit_dq_du)

    def elimination_order(self) -> tuple[IntArray, IntArray]:
        """(rows, columns) of the Jacobian in a fill-reducing order: node by node in the
        minimum-degree order of the network graph, each node's P and Q rows and angle and
        magnitude columns together, the restoration rows and the nu and u_v columns last.
        Computed once per network."""
        if self._order is None:
            lay = self.layout
            n = self.net.n_node
            nodes = graph_order(self.admittance.pattern_rows, self.admittance.pattern_cols, n)
            n_p, n_q, n_th, n_vm = len(lay.p_rows), len(lay.q_rows), len(lay.theta), len(lay.vm)
            pairs_r = np.stack([_position(lay.p_rows, n)[nodes], _position(lay.q_rows, n, n_p)[nodes]], axis=1).ravel()
            pairs_c = np.stack([_position(lay.theta, n)[nodes], _position(lay.vm, n, n_th)[nodes]], axis=1).ravel()
            rows = np.concatenate([pairs_r[pairs_r >= 0], n_p + n_q + np.arange(len(lay.restore))])
            cols = np.concatenate([pairs_c[pairs_c >= 0], np.arange(n_th + n_vm, lay.size)])
            self._order = (rows, cols)
        return self._order

    def equation_label(self, row: int) -> str:
        lay, ids = self.layout, self.net.node_ids
        n_p, n_q = len(lay.p_rows), len(lay.q_rows)
        if row < n_p:
            return f"P balance at {ids[lay.p_rows[row]]}"
        if row < n_p + n_q:
            return f"Q balance at {ids[lay.q_rows[row - n_p]]}"
        return f"|V| restoration at {ids[lay.restore[row - n_p - n_q]]}"


def _position(index: IntArray, n: int, offset: int = 0) -> IntArray:
    """Map node -> row (or column) of the Jacobian, -1 where the node has none."""
    where = np.full(n, -1, dtype=np.int64)
    where[index] = offset + np.arange(len(index))
    return where


class JacobianPattern:
    """Where every Jacobian entry goes, fixed once per network so that each iteration
    only computes values and drops them into place (no sparse-matrix arithmetic).

    Entries come in two groups. The first never repeats a position: the four network
    blocks on Y's pattern (device terms already added to their diagonal), the nu column
    and the restoration rows; they are placed by one permutation. The second may land on
    a taken position (the hierarchical dP/d delta_m term, two units of one controller on
    one node) and is added.
    """

    def __init__(self, form: Formulation) -> None:
        net, lay = form.net, form.layout
        n = net.n_node
        n_p, n_q, n_th, n_vm = len(lay.p_rows), len(lay.q_rows), len(lay.theta), len(lay.vm)
        p_row = _position(lay.p_rows, n)
        q_row = _position(lay.q_rows, n, n_p)
        th_col = _position(lay.theta, n)
        vm_col = _position(lay.vm, n, n_th)
        rows, cols = form.admittance.pattern_rows, form.admittance.pattern_cols
        nu_col = n_th + n_vm
        uv_col = nu_col + int(lay.has_nu)
        blocks = [
            (p_row[rows], th_col[cols]),
            (p_row[rows], vm_col[cols]),
            (q_row[rows], th_col[cols]),
            (q_row[rows], vm_col[cols]),
        ]
        self._keep = [(r >= 0) & (c >= 0) for r, c in blocks]
        all_rows = [r[k] for (r, _), k in zip(blocks, self._keep, strict=True)]
        all_cols = [c[k] for (_, c), k in zip(blocks, self._keep, strict=True)]
        self._has_nu = lay.has_nu
        if lay.has_nu:
            all_rows += [p_row[lay.p_rows], q_row[lay.q_rows]]
            all_cols += [np.full(n_p + n_q, nu_col)]
        n_restore = len(lay.restore)
        all_rows.append(n_p + n_q + np.arange(n_restore))
        all_cols.append(form._restore_cols + n_th)
        units = net.units
        hier = form._unit_reads_angle
        driven = units.controller >= 0
        extra_rows = np.concatenate([p_row[units.node[hier]], q_row[units.node[driven]]])
        extra_cols = np.concatenate([np.full(int(hier.sum()), th_col[form._m]), uv_col + units.controller[driven]])
        self._extra_keep = (extra_rows >= 0) & (extra_cols >= 0)
        self._n_hier = int(hier.sum())
        self._p_rows, self._q_rows = lay.p_rows, lay.q_rows
        self._n_restore = n_restore

        size = lay.size
        main_rows, main_cols = np.concatenate(all_rows), np.concatenate(all_cols)
        linear = np.concatenate([main_cols * size + main_rows, (extra_cols * size + extra_rows)[self._extra_keep]])
        unique, slot = np.unique(linear, return_inverse=True)
        self._main_slot = slot[: len(main_rows)]
        self._extra_slot = slot[len(main_rows) :]
        self.slot_rows: IntArray = unique % size
        self.slot_cols: IntArray = unique // size
        self.indices = self.slot_rows.astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(self.slot_cols, minlength=size))]).astype(np.int32)
        self.nnz = len(unique)
        self.size = size

    def to_sparse(self, data: FloatArray) -> sp.csc_array:
        return sp.csc_array((data, self.indices, self.indptr), shape=(self.size, self.size))

    def to_dense(self, data: FloatArray) -> FloatArray:
        matrix = np.zeros((self.size, self.size))
        matrix[self.slot_rows, self.slot_cols] = data
        return matrix

    def values(
        self,
        ds_dth: ComplexArray,
        ds_dvm: ComplexArray,
        ds_dnu: ComplexArray,
        g_angle: FloatArray,
        du_q: FloatArray,
    ) -> FloatArray:
        """The Jacobian's entries from dS/dtheta and dS/d|V| on Y's pattern, dS/dnu per
        node, the hierarchical angle gains and the dQ/du_v of every driven unit."""
        keep = self._keep
        parts = [ds_dth.real[keep[0]], ds_dvm.real[keep[1]], ds_dth.imag[keep[2]], ds_dvm.imag[keep[3]]]
        if self._has_nu:
            parts += [ds_dnu.real[self._p_rows], ds_dnu.imag[self._q_rows]]
        parts.append(np.ones(self._n_restore))
        data = np.zeros(self.nnz)
        data[self._main_slot] = np.concatenate(parts)
        np.add.at(data, self._extra_slot, np.concatenate([g_angle, du_q])[self._extra_keep])
        return data
