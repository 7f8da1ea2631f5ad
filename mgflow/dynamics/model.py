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

from mgflow import devices
from mgflow.case.model import Case
from mgflow.dynamics.parameters import Dynamics
from mgflow.errors import ConvergenceError, SingularMatrixError
from mgflow.network import (
    FloatArray,
    IntArray,
    Network,
)


@dataclass(frozen=True)
class Invariant:
    """A linear combination of states (a row of C) that the model keeps constant, or, for the
    flux of a loop of lossless branches in the rotating frame, one of a pair that turns with
    the frame: either way the null space of C is one the model's A maps into itself."""

    label: str
    columns: IntArray
    weights: FloatArray


@dataclass(frozen=True)
class StationaryParts:
    """What the stationary-frame model adds: its time symbol (a slack turns with it), the
    bridge voltages it takes as inputs and the references its units ask of them (per unit
    alpha, beta in p.u. of the phase peak, in the order of the units), and the angle states,
    which advance by 2 pi per period at omega*. In a droop-only island the time symbol is
    ``clock_unit``'s angle over omega* (the real time is its integral of 1 / nu)."""

    time: Any
    bridge: Any
    reference: Any
    angle_states: IntArray
    clock_unit: str | None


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
    outputs: ca.Function  # (x, z, p) -> output vector, see output_names; (x, z, p, t) when stationary
    output_names: list[str]
    invariants: list[Invariant]  # KCL at inductive nodes, loop fluxes, the secondary's angle reference
    inductance_pu: FloatArray  # per state: the series reactance of a current state (0 elsewhere)
    node_kind: list[str]  # per node: source, capacitive, algebraic, inductive
    unit_states: list[IntArray]  # per unit: the states frozen when it is disconnected
    unit_current_states: list[IntArray]  # per unit: the currents it forces to zero when disconnected
    stationary: StationaryParts | None = None  # set when built in the stationary frame
    probes: tuple[str, ...] = ()  # the nodes given a current source (build_model's injected)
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
            # Only the one asked for is differentiated (each Jacobian is a symbolic pass).
            outputs = {
                "f": lambda: [f],
                "g": lambda: [g],
                "blocks": lambda: [ca.jacobian(f, x), ca.jacobian(f, z), ca.jacobian(g, x), ca.jacobian(g, z)],
                "gz": lambda: [ca.jacobian(g, z)],
            }
            self._functions[name] = ca.Function(f"dae_{name}", [x, z, p], outputs[name]())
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
            try:
                step = scipy.sparse.linalg.splu(gz).solve(g)
            except RuntimeError as error:  # SuperLU: "Factor is exactly singular"
                lost = ", ".join(self.undetermined(x, z, p)) or "its voltages"
                raise SingularMatrixError(f"the network's algebraic equations do not determine {lost}") from error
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

    def undetermined(self, x: FloatArray, z: FloatArray, p: FloatArray) -> list[str]:
        """The algebraic variables no equation depends on at (x, z, p): a node voltage whose
        every element to ground is switched off (g_z's column of it all zero)."""
        if not self.n_z:
            return []
        gz = _to_scipy(self.function("gz")(x, z, p))
        return [self.algebraic_names[k] for k in np.flatnonzero(abs(gz).max(axis=0).toarray().ravel() == 0.0)]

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


def build_model(case: Case, net: Network | None = None) -> Model:
    """The averaged model of ``case`` (optionally on its already compiled network), as
    ``mgflow.dynamics.builder`` writes it."""
    from mgflow.dynamics.builder import build_model as build

    return build(case, net)


def droop_slopes_pu(net: Network, kp_rad_s_w: FloatArray, kq_v_var: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(p.u. frequency per p.u. power, p.u. voltage per p.u. reactive power): the inverses of
    the power-flow gains of ``mgflow.devices``."""
    g_f = devices.frequency_gain_pu(kp_rad_s_w, net.omega_nom_rad_s, net.s_base_va)
    g_q = devices.voltage_gain_pu(kq_v_var, net.units.v_base_v, net.s_base_va)
    return np.asarray(1.0 / g_f, dtype=float), np.asarray(1.0 / g_q, dtype=float)


def _to_scipy(matrix: ca.DM) -> scipy.sparse.csc_matrix:
    colind, row = matrix.sparsity().get_ccs()
    return scipy.sparse.csc_matrix((np.array(matrix.nonzeros(), dtype=float), row, colind), shape=matrix.shape)
