"""Closed-loop impedances: the averaged model linearised at the power flow's point, every
control active (each unit's power filter, droop, voltage and current loops, the PLL and the
secondary control, the loads' and sources' lags), driven by a current source at a node.

The model carries each probe as a current state in its dq frame (``build_model(...,
injected=)``), so that a probe at stationary frequency f (negative: negative sequence) is
the input y = I e^{j Omega t} with Omega = 2 pi f - omega_1, omega_1 the frame's speed at
the operating point. Linearised, with the algebraic variables eliminated,

    x' = A x + B(f) y,    v = C x + D(f) y,

where B and D depend on f only through the probes' own rate y' = j Omega y (at a node where
only inductors meet Kirchhoff's law is written on the currents' derivatives), affinely. As
space vectors, the voltage at f per unit current at f is

    Z(f) = 1/2 [1, j] (C (j Omega - A)^-1 B(f) + D(f)) [1, -j]^T,

the positive-sequence (or, at -f, negative-sequence) driving-point or transfer impedance of
the whole linearised model, the coupling to the mirror frequency 2 f_1 - f through the
controls included. In a droop island the frame turns with the first unit, whose angle moves
with the probe: its perturbation dtheta = omega* dnu_1 / s turns every voltage, v -> v +
j V0 dtheta (kept out of A, where its integrator would make a Jordan block with the modes
that the invariants hold at zero; it puts a pole at the island's frequency). With
A = V diag(lambda) V^-1 once, each frequency costs a product over the modes, not a solve.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg
import scipy.sparse.linalg

from mgflow.case.model import Case
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.model import Model
from mgflow.dynamics.operating_point import accurate_power_flow, power_flow_point
from mgflow.errors import CaseError
from mgflow.network import ComplexArray, FloatArray, IntArray

# The modes' form is checked against a direct solve at a few frequencies; a worse agreement
# means eigenvectors too ill-conditioned for it, and every frequency is solved directly.
MODAL_CHECK_REL = 1e-9
# The state matrix is formed dense and decomposed once: O(n^3) time, O(n^2) memory (2000
# states: about 10 s and 64 MB); larger models are refused, not left to run for minutes.
DENSE_STATES_MAX = 2000


@dataclass(frozen=True)
class Linear:
    """x' = A x + B y, v = C x + D y between the probes and the node voltages as space
    vectors ([1, j] C, B [1, -j]^T / 2), and the frame's speed nu_1 = E x + F y (p.u.): in
    a droop island each voltage turns by j V0 dtheta, dtheta = omega* nu_1 / s."""

    a: FloatArray
    b: ComplexArray  # (states, nodes)
    c: ComplexArray  # (nodes, states)
    d: ComplexArray  # (nodes, nodes)
    e: FloatArray  # (states,), zero where the frame turns at omega*
    f: ComplexArray  # (nodes,)
    turn: ComplexArray  # (nodes,): omega* j V0, zero where the frame turns at omega*
    omega_frame_rad_s: float

    def solved(self, f_hz: float) -> ComplexArray:
        """(seen, into) at one stationary frequency, by a dense solve."""
        s = 1j * (2.0 * math.pi * f_hz - self.omega_frame_rad_s)
        x = np.linalg.solve(s * np.eye(len(self.a)) - self.a, self.b)
        nu = (self.e @ x + self.f) / s
        return np.asarray(self.c @ x + self.d + self.turn[:, None] * nu[None, :])


@dataclass(frozen=True)
class ClosedLoop:
    """The linearised model between a probe at each node and the node voltages, in p.u.:
    at f = 0 and its (exact) d/df, and in modal form."""

    nodes: tuple[str, ...]
    at_zero: Linear
    slope: Linear  # B, D and F's d/df (A, C, E do not depend on f)
    eigenvalues: ComplexArray
    left: ComplexArray  # (nodes, modes): C V
    left_frame: ComplexArray  # (nodes, modes): turn E V
    right: tuple[ComplexArray, ComplexArray]  # (modes, nodes): V^-1 B at f = 0, and d/df
    modal: bool  # the modal form passed its check

    def impedances_pu(self, f_hz: FloatArray, into: IntArray, seen: IntArray) -> ComplexArray:
        """(frequencies, pairs): the voltage at node seen[k] per unit current into node
        into[k] at each stationary frequency f, as space vectors (at a negative f a
        negative-sequence one, whose ratio is the conjugate of the sequence phasors')."""
        f = np.asarray(f_hz, dtype=float)
        if not self.modal:
            return np.array([self._solved(float(w))[seen, into] for w in f])
        lin0, lin1 = self.at_zero, self.slope
        s = 1j * (2.0 * math.pi * f - lin0.omega_frame_rad_s)
        weights = 1.0 / (s[:, None] - self.eigenvalues[None, :])  # (frequencies, modes)
        total = np.zeros((len(f), len(into)), dtype=complex)
        for k, (right, lin) in enumerate(zip(self.right, (lin0, lin1), strict=True)):
            through = weights @ (self.left[seen].T * right[:, into])
            frame = (weights @ (self.left_frame[seen].T * right[:, into])) / s[:, None]
            frame += (lin0.turn[seen] * lin.f[into])[None, :] / s[:, None]
            total += (f[:, None] if k else 1.0) * (through + frame + lin.d[seen, into][None, :])
        return total

    def slopes_pu(self, f_hz: FloatArray, into: IntArray, seen: IntArray) -> ComplexArray:
        """(frequencies, pairs): d/df of ``impedances_pu`` (per Hz), exact: each term's
        chain rule through s = j (2 pi f - omega_1) (ds/df = 2 pi j; the modes' weights
        1 / (s - lambda) give -2 pi j / (s - lambda)^2, the frame's 1 / s its -2 pi j / s^2)
        and through B, D and F, affine in f (their slope the model's own d/df)."""
        f = np.asarray(f_hz, dtype=float)
        if not self.modal:
            return np.array([self._solved_slope(float(w))[seen, into] for w in f])
        lin0, ds = self.at_zero, 2j * math.pi
        s = (1j * (2.0 * math.pi * f - lin0.omega_frame_rad_s))[:, None]
        weights = 1.0 / (s - self.eigenvalues[None, :])
        squared = weights * weights

        def parts(k: int) -> tuple[ComplexArray, ComplexArray]:
            """The law's term k (the f^k one) at f, and its d/df at fixed f^k."""
            lin, right = (lin0, self.slope)[k], self.right[k]
            modes = self.left[seen].T * right[:, into]
            frame_modes = self.left_frame[seen].T * right[:, into]
            frame = weights @ frame_modes + (lin0.turn[seen] * lin.f[into])[None, :]
            value = weights @ modes + frame / s + lin.d[seen, into][None, :]
            return value, -ds * (squared @ modes + (squared @ frame_modes) / s + frame / (s * s))

        (_, slope_0), (value_1, slope_1) = parts(0), parts(1)
        return np.asarray(value_1 + slope_0 + f[:, None] * slope_1)

    def _solved_slope(self, f_hz: float) -> ComplexArray:
        """(seen, into): d/df of ``_solved`` by two solves of (s I - A): x = (s I - A)^-1 B(f)
        and its dx/df = (s I - A)^-1 (dB/df - 2 pi j x)."""
        lin0, lin1 = self.at_zero, self.slope
        s, ds = 1j * (2.0 * math.pi * f_hz - lin0.omega_frame_rad_s), 2j * math.pi
        m = s * np.eye(len(lin0.a)) - lin0.a
        x = np.linalg.solve(m, lin0.b + f_hz * lin1.b)
        dx = np.linalg.solve(m, lin1.b - ds * x)
        nu = (lin0.e @ x + lin0.f + f_hz * lin1.f) / s
        dnu = (lin0.e @ dx + lin1.f) / s - ds * nu / s
        return np.asarray(lin0.c @ dx + lin1.d + lin0.turn[:, None] * dnu[None, :])

    def _solved(self, f_hz: float) -> ComplexArray:
        lin0, lin1 = self.at_zero, self.slope
        at_f = dataclasses.replace(lin0, b=lin0.b + f_hz * lin1.b, d=lin0.d + f_hz * lin1.d, f=lin0.f + f_hz * lin1.f)
        return at_f.solved(f_hz)


def closed_loop(case: Case, nodes: tuple[str, ...]) -> ClosedLoop:
    """The model of ``case`` with a probe at each of ``nodes``, linearised at the power
    flow's point, read at their voltages."""
    model = build_model(case, injected=nodes)
    if model.n_x - 2 * len(nodes) > DENSE_STATES_MAX:
        raise CaseError(
            f"--units closed-loop forms the averaged model's state matrix dense: this case's has "
            f"{model.n_x - 2 * len(nodes)} states, more than {DENSE_STATES_MAX}; the passive scan takes it"
        )
    x, z = power_flow_point(model, accurate_power_flow(case))
    p = model.p_nominal.copy()
    rate = np.array([model.parameter_index[f"{node}.inj.f_hz"] for node in nodes], dtype=np.int64)
    p[rate] = 0.0
    at_zero = _linearised(model, x, z, p, nodes)
    p[rate] = 1.0
    at_one = _linearised(model, x, z, p, nodes)
    slope = dataclasses.replace(at_zero, b=at_one.b - at_zero.b, d=at_one.d - at_zero.d, f=at_one.f - at_zero.f)
    eigenvalues, vectors = scipy.linalg.eig(at_zero.a)
    inverse = np.linalg.solve(vectors, np.eye(len(vectors)))
    loop = ClosedLoop(
        nodes=nodes,
        at_zero=at_zero,
        slope=slope,
        eigenvalues=eigenvalues,
        left=at_zero.c @ vectors,
        left_frame=at_zero.turn[:, None] * (at_zero.e @ vectors)[None, :],
        right=(inverse @ at_zero.b, inverse @ slope.b),
        modal=True,
    )
    return _checked(loop, case.omega_nom_rad_s / (2.0 * math.pi))


def _checked(loop: ClosedLoop, f_nom_hz: float) -> ClosedLoop:
    """The modal form where it agrees with direct solves at a few frequencies, else direct."""
    probe = f_nom_hz * np.array([0.37, 1.9, 13.0, 71.0, -2.3])
    every = np.arange(len(loop.nodes))
    into, seen = np.repeat(every, len(every)), np.tile(every, len(every))
    modal = loop.impedances_pu(probe, into, seen)
    direct = np.array([loop._solved(float(f))[seen, into] for f in probe])
    scale = np.max(np.abs(direct), axis=1, keepdims=True)
    if np.max(np.abs(modal - direct) / np.where(scale > 0, scale, 1.0)) <= MODAL_CHECK_REL:
        return loop
    return dataclasses.replace(loop, modal=False)


def _linearised(model: Model, x: FloatArray, z: FloatArray, p: FloatArray, nodes: tuple[str, ...]) -> Linear:
    """The model at (x, z, p) between its probes and the voltages of ``nodes``, the algebraic
    variables eliminated."""
    fx, fz, gx, gz = (block.toarray() for block in model.jacobian_blocks(x, z, p))
    names = model.output_index
    rows = np.array([names[f"{node}.v_{part}"] for node in nodes for part in ("d", "q")], dtype=np.int64)
    probes = np.array([model.state_index[f"{node}.inj.{part}"] for node in nodes for part in ("d", "q")])
    kept = np.setdiff1d(np.arange(model.n_x), probes)
    hx, hz = _output_jacobian(model, x, z, p)
    # dz/dx with g held at zero
    zx = -scipy.sparse.linalg.splu(scipy.sparse.csc_matrix(gz)).solve(gx) if model.n_z else np.zeros((0, model.n_x))
    fx_total, hx_total = fx + fz @ zx, hx + hz @ zx
    into = np.kron(np.eye(len(nodes)), np.array([[0.5], [-0.5j]]))  # (probes, nodes): [1, -j]^T / 2 each
    out = np.kron(np.eye(len(nodes)), np.array([[1.0, 1.0j]]))  # (nodes, rows): [1, j] each
    net = model.net
    omega = net.omega_nom_rad_s
    e, f_frame, turn, omega_frame = (
        np.zeros(len(kept)),
        np.zeros(len(nodes), dtype=complex),
        np.zeros(len(nodes), dtype=complex),
        omega,
    )
    if not net.frequency_fixed:
        # The frame turns with the first unit: nu_1 moves with the probe, and so does its angle.
        frame = names[f"{net.units.ids[0]}.nu"]
        outputs = np.asarray(model.outputs(x, z, p), dtype=float).ravel()
        omega_frame = omega * float(outputs[frame])
        e = hx_total[frame, kept]
        f_frame = hx_total[frame, probes] @ into
        turn = omega * 1j * (out @ outputs[rows])
    return Linear(
        a=fx_total[np.ix_(kept, kept)],
        b=fx_total[np.ix_(kept, probes)] @ into,
        c=out @ hx_total[np.ix_(rows, kept)],
        d=out @ hx_total[np.ix_(rows, probes)] @ into,
        e=e,
        f=f_frame,
        turn=turn,
        omega_frame_rad_s=omega_frame,
    )


def _output_jacobian(model: Model, x: FloatArray, z: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
    key = ("output_jacobian",)
    if key not in model.built:
        xs, zs, ps = model.dae["x"], model.dae["z"], model.dae["p"]
        out = model.outputs(xs, zs, ps)
        model.built[key] = ca.Function("output_jacobian", [xs, zs, ps], [ca.jacobian(out, xs), ca.jacobian(out, zs)])
    hx, hz = model.built[key](x, z, p)
    return np.asarray(ca.DM(hx), dtype=float), np.asarray(ca.DM(hz), dtype=float)
