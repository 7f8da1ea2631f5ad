"""The period map x(0) -> x(T) of the stationary-frame model with its bridges, in CasADi.

The integrator is the classical fourth-order Runge-Kutta method on the ODE that is left once
the algebraic node voltages are eliminated (they are affine in themselves: Kirchhoff's law
at a node without capacitance is linear in its voltage). It is explicit, so one step is a
fixed expression that CasADi compiles to C, and it keeps every linear invariant of the
model (Kirchhoff's law where only inductors meet) exactly.

Switching (symmetric regular-sampled sine-triangle PWM, one sample at each carrier peak, as
a digital controller does): at the peak each switched leg's reference m is sampled, and the
leg is at +v_dc/2 from (1 - m) T_c / 4 to T_c - (1 - m) T_c / 4, at -v_dc/2 otherwise. The
carrier period is split exactly at the sorted switching instants (a sorting network of
fmin/fmax, so the instants stay differentiable functions of the sampled state) and each
piece is integrated with the bridge voltage it has; no step is longer than T_c / steps.
The period map is then a smooth function of x(0) wherever no two instants cross, and
continuous where they do: Newton on it converges quadratically.

One builder (``build_period_functions``) folds a carrier window over the period: this
common carrier's (``CommonCarrier``), or, where the carriers have phases of their own or
follow their units' angles, the segmented one of ``interleaved``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np
import scipy.linalg

from mgflow.converters import Bridges
from mgflow.dynamics.model import Model
from mgflow.errors import CaseError
from mgflow.network import FloatArray, IntArray
from mgflow.periodic.interleaved import Sampling, SegmentedCarrier
from mgflow.periodic.steps import (
    BLOCK,
    LaneBodies,
    bridge_column,
    merged,
    rise_delays,
    rk4_step,
    rk4_tangent,
    sorted_network,
    step_tangent,
)


@dataclass(frozen=True)
class PeriodFunctions:
    """CasADi functions of (x0, p): the state after one period, Phi v (one direction or a
    block), and a period's record (each step's end time, bridge voltages and outputs)."""

    period: ca.Function  # (x0, p) -> x(T)
    tangent: ca.Function  # (x0, p, v) -> (x(T), Phi v)
    block_tangent: ca.Function  # (x0, p, V) -> (x(T), Phi V) for BLOCK columns at once
    record: ca.Function  # (x0, p) -> (t (1 x steps), U (2 n_sw x steps), the outputs at each step's end)
    steps_per_period: int
    steps_per_carrier: int  # the bound T_c / steps on every step
    carrier: ca.Function  # (x, tk, p) -> the state a carrier period after x, sampled at tk
    # kind ("exact" or "dee") -> ([x, V], tk, p) -> [the carrier's end, its transition times V]
    # for V of BLOCK columns: the step's own derivative (exact) or its exponential expansion
    carrier_tangent: Callable[[str], ca.Function]
    # C in place of CasADi's for the functions named (the block step's lanes), wherever
    # these functions are compiled (written then)
    bodies: Mapping[str, str]


@dataclass(frozen=True)
class Ode:
    f: ca.Function  # (t, x, p, u) -> dx/dt
    reference: ca.Function  # (t, x, p) -> per switched unit alpha, beta of its reference
    outputs: ca.Function  # (t, x, p) -> the model's outputs (Model.output_names)
    n_x: int
    n_p: int
    n_u: int
    # (t, x, p) -> (lag, rate) per switched unit of a droop island, whose carriers follow
    # their own angles: t - its angle / omega* and d(angle / omega*)/dt (``own_clocks``)
    lock: ca.Function | None = None
    locked: tuple[bool, ...] = ()  # per switched unit: its carrier follows its own angle


def ode_of(model: Model, bridges: Bridges, x_pivot: FloatArray) -> Ode:
    """dx/dt of the stationary model with the algebraic voltages eliminated, the averaged
    bridges making their references and the switched bridges' voltages left as inputs; the
    elimination pivots as it would at ``x_pivot``."""
    st = model.stationary
    if st is None:
        raise ValueError("the period map needs the model built in the stationary frame")
    x, z, p = model.dae["x"], model.dae["z"], model.dae["p"]
    ode, reference = model.dae["ode"], st.reference
    outputs = model.outputs(x, z, p, st.time)
    if model.n_z:
        alg = model.dae["alg"]
        g_z = ca.jacobian(alg, z)
        if ca.depends_on(g_z, z):
            raise CaseError("the network's algebraic equations are not linear in its voltages (mgflow pss)")
        z_of_x = _solve(g_z, -ca.substitute(alg, z, ca.SX.zeros(model.n_z)), pivots_at(model, x_pivot))
        ode = ca.substitute(ode, z, z_of_x)
        reference = ca.substitute(reference, z, z_of_x)
        outputs = ca.substitute(outputs, z, z_of_x)
    pairs = [(2 * u, 2 * u + 1) for u in range(len(bridges.switched))]
    averaged = [k for u, pair in enumerate(pairs) if not bridges.switched[u] for k in pair]
    switched = [k for u, pair in enumerate(pairs) if bridges.switched[u] for k in pair]
    bridge = st.bridge
    if averaged:
        ode = ca.substitute(ode, bridge[averaged], reference[averaged])
    u = bridge[switched] if switched else ca.SX(0, 1)
    ref = reference[switched] if switched else ca.SX(0, 1)
    locked = _locked(model, bridges)
    return Ode(
        f=ca.Function("f", [st.time, x, p, u], [ode]),
        reference=ca.Function("reference", [st.time, x, p], [ref]),
        outputs=ca.Function("outputs", [st.time, x, p], [outputs]),
        n_x=model.n_x,
        n_p=p.shape[0],
        n_u=u.shape[0],
        lock=own_clocks(model, bridges, ode, u) if any(locked) else None,
        locked=locked if any(locked) else (),
    )


def _locked(model: Model, bridges: Bridges) -> tuple[bool, ...]:
    """Per switched unit: its carrier follows its own angle (a droop island's units other
    than the clock, whose angle is the time itself)."""
    st = model.stationary
    units = [unit for unit, s in zip(model.net.units.ids, bridges.switched, strict=True) if s]
    if st is None or st.clock_unit is None:
        return (False,) * len(units)
    return tuple(f"{unit}.delta" in model.state_names for unit in units)


def own_clocks(model: Model, bridges: Bridges, ode: Any, u: Any) -> ca.Function:
    """(t, x, p) -> (lag, rate): per switched unit, t - its angle / omega* (how much later
    its own carrier runs than the clock's) and the rate of its angle / omega* (its
    frequency over the clock's, which its pulses' widths follow); 0 and 1 for the clock."""
    st = model.stationary
    assert st is not None
    x, names, omega = model.dae["x"], model.state_names, model.net.omega_nom_rad_s
    lags, rates = [], []
    for unit, s in zip(model.net.units.ids, bridges.switched, strict=True):
        if not s:
            continue
        name = f"{unit}.delta"
        row = names.index(name) if name in names else None
        lags.append(ca.SX(0.0) if row is None else st.time - x[row] / omega)
        rates.append(ca.SX(1.0) if row is None else ode[row] / omega)
    rate = ca.vertcat(*rates)
    assert not ca.depends_on(rate, u), "a droop unit's frequency follows its filtered power, not its bridge"
    return ca.Function("lock", [st.time, x, model.dae["p"]], [ca.vertcat(*lags), rate])


def pivots_at(model: Model, x: FloatArray) -> IntArray:
    """The row order of partial pivoting on g_z at x: CasADi's symbolic solve pivots on
    nothing, and where a network's voltages couple its pivots cancel to round-off (the
    voltage then jumps by 1e-4 p.u. for a change of 1e-12 in a state)."""
    g_z = model.function("gz")(x, np.zeros(model.n_z), model.p_nominal)
    permutation = scipy.linalg.lu(np.asarray(ca.DM(g_z).full(), dtype=float))[0]
    return np.asarray(np.argmax(permutation, axis=0), dtype=np.int64)


def _solve(a: Any, b: Any, rows: IntArray) -> Any:
    """a^-1 b by Gaussian elimination in the row order ``rows`` (dense; SX drops the zeros)."""
    n = a.shape[0]
    m = [[a[int(r), c] for c in range(n)] + [b[int(r)]] for r in rows]
    for k in range(n):
        for i in range(k + 1, n):
            if ca.is_equal(m[i][k], 0):
                continue
            factor = m[i][k] / m[k][k]
            m[i] = [m[i][c] - factor * m[k][c] if c > k else 0 for c in range(n + 1)]
    z: list[Any] = [0] * n
    for k in range(n - 1, -1, -1):
        z[k] = (m[k][n] - sum((m[k][c] * z[c] for c in range(k + 1, n)), ca.SX(0))) / m[k][k]
    return ca.vertcat(*z)


class CarrierWindow(Protocol):
    """One carrier period of the map, from its state y at the carrier's start tk: the
    common carrier (``CommonCarrier``: y = x) or the segmented one of interleaved or
    locked carriers (``interleaved.SegmentedCarrier``: y = x and the held samples)."""

    n_y: int
    n_p: int
    n_steps: int  # RK4 steps of one carrier period
    carrier: ca.Function  # (y, tk, p) -> y a carrier period on
    carrier_record: ca.Function  # (y, tk, p) -> (y a carrier on, each step's end, bridge voltages, outputs)

    def carried(self, name: str, step: ca.Function, k: int) -> ca.Function:
        """([y, V], tk, p) -> [y a carrier on, V carried by ``step``] for V of k columns."""
        ...

    def carrier_tangent(self, name: str, step: ca.Function) -> ca.Function:
        """``carried`` for BLOCK columns as the compiled function ``name`` of the methods."""
        ...


def build_period_functions(
    bridges: Bridges, ode: Ode, max_step_s: float, sampling: Sampling | None = None
) -> PeriodFunctions:
    """The period functions of ``ode`` (``ode_of``); ``max_step_s`` bounds the step
    (stability of the explicit method on the model's fastest mode) besides T_c / steps.
    ``sampling`` None: every switched unit samples at the common carrier's peak, one
    segment (``CommonCarrier``, on x); else the units sample where ``sampling`` says, the
    carrier cut into segments at their slots (``interleaved``, on x and the held samples).

    Each function is the carrier window folded over the m_f carriers of a period. The
    tangents are forward-mode AD written at the level of one step: each step carries
    its directions beside the state, with the derivatives of its start and length (the
    switching instants move with the sampled state), so a product costs a few steps'
    worth, not a differentiation of the whole loop."""
    steps = carrier_steps(bridges, max_step_s)
    rk4 = rk4_step(ode)
    window: CarrierWindow = (
        CommonCarrier(bridges, ode, rk4, steps)
        if sampling is None
        else SegmentedCarrier(bridges, ode, rk4, steps, sampling)
    )

    def carrier_tangent(kind: str) -> ca.Function:
        return window.carrier_tangent(f"carrier_{kind}", step_tangent(kind, rk4, ode, BLOCK))

    return PeriodFunctions(
        period=_period(window, bridges),
        tangent=_period_tangent("tangent", window.carried("tangent", rk4_tangent(rk4, 1), 1), window, bridges, 1),
        block_tangent=_period_tangent(
            "block_tangent", window.carried("block_tangent", rk4_tangent(rk4, BLOCK), BLOCK), window, bridges, BLOCK
        ),
        record=_record(window, bridges),
        steps_per_period=window.n_steps * bridges.m_f,
        steps_per_carrier=steps,
        carrier=window.carrier,
        carrier_tangent=carrier_tangent,
        bodies=LaneBodies(rk4, BLOCK),
    )


def carrier_steps(bridges: Bridges, max_step_s: float) -> int:
    """The RK4 steps of one carrier period: its steps_per_carrier, or more where the model's
    fastest mode bounds the step to ``max_step_s``."""
    return max(bridges.steps_per_carrier, math.ceil(bridges.carrier_s / max_step_s))


def half_period(functions: PeriodFunctions, bridges: Bridges) -> ca.Function:
    """(x0, p) -> x(T/2): the first m_f / 2 carrier periods (m_f even)."""
    carrier = functions.carrier
    x0, p = ca.MX.sym("x0", carrier.size1_in(0)), ca.MX.sym("p", carrier.size1_in(2))
    count = bridges.m_f // 2
    starts = bridges.carrier_s * ca.DM(np.arange(count)).T
    return ca.Function("half_period", [x0, p], [carrier.fold(count)(x0, starts, ca.repmat(p, 1, count))])


def _carrier_starts(bridges: Bridges) -> Any:
    return bridges.carrier_s * ca.DM(np.arange(bridges.m_f)).T


def _period(window: CarrierWindow, bridges: Bridges) -> ca.Function:
    """(y0, p) -> y(T): the window folded over the period; fold keeps the last state only."""
    y0, p = ca.MX.sym("y0", window.n_y), ca.MX.sym("p", window.n_p)
    y_t = window.carrier.fold(bridges.m_f)(y0, _carrier_starts(bridges), ca.repmat(p, 1, bridges.m_f))
    return ca.Function("period", [y0, p], [y_t])


def _period_tangent(name: str, carried: ca.Function, window: CarrierWindow, bridges: Bridges, k: int) -> ca.Function:
    """(y0, p, V) -> (y(T), Phi V) for V of k columns (k = 1: (y0, p, v)): the state and its
    directions travel together as the columns of one matrix, which fold carries."""
    y0, p, v = ca.MX.sym("y0", window.n_y), ca.MX.sym("p", window.n_p), ca.MX.sym("V", window.n_y, k)
    yv_t = carried.fold(bridges.m_f)(ca.horzcat(y0, v), _carrier_starts(bridges), ca.repmat(p, 1, bridges.m_f))
    return ca.Function(name, [y0, p, v], [yv_t[:, 0], yv_t[:, 1:]])


def _record(window: CarrierWindow, bridges: Bridges) -> ca.Function:
    """One period: each step's end time, bridge voltages and the model's outputs there."""
    y0, p = ca.MX.sym("y0", window.n_y), ca.MX.sym("p", window.n_p)
    starts, repeated = _carrier_starts(bridges), ca.repmat(p, 1, bridges.m_f)
    _, *recorded = window.carrier_record.mapaccum("record", bridges.m_f)(y0, starts, repeated)
    return ca.Function("record", [y0, p], recorded)


class CommonCarrier:
    """The carrier window when every switched unit samples at the common carrier's peak: one
    segment on x alone, its first half cut at the legs' rising instants and its second half
    the mirror (``_pieces``); the segmented window's one-segment case without its held
    samples, which the peak sample makes unneeded (the pulse ends within its carrier)."""

    def __init__(self, bridges: Bridges, ode: Ode, rk4: ca.Function, steps: int) -> None:
        t_c = bridges.carrier_s
        x0, p, tk = ca.MX.sym("x0", ode.n_x), ca.MX.sym("p", ode.n_p), ca.MX.sym("tk")
        half_dc = [h for h, s in zip(bridges.half_dc_pu, bridges.switched, strict=True) if s]
        pieces = _pieces(ode, half_dc, t_c, steps) if half_dc else None
        self.schedule = schedule = _Schedule(pieces, x0, tk, p, t_c, steps)
        self.n_y, self.n_p, self.n_steps = ode.n_x, ode.n_p, schedule.n_steps
        n_steps = schedule.n_steps
        # fold keeps the last state only: the steps between are never stored.
        args = (schedule.t, schedule.h, ca.repmat(p, 1, n_steps), schedule.u)
        self.carrier = ca.Function("carrier", [x0, tk, p], [rk4.fold(n_steps)(x0, *args)])
        xs = rk4.mapaccum("steps", n_steps)(x0, *args)
        ends = schedule.t + schedule.h
        outputs = ode.outputs.map(n_steps)(ends, xs, ca.repmat(p, 1, n_steps))
        self.carrier_record = ca.Function("carrier_record", [x0, tk, p], [xs[:, -1], ends, schedule.u, outputs])

    def carried(self, name: str, step: ca.Function, k: int) -> ca.Function:
        schedule = self.schedule
        x0, tk, p, n = schedule.x0, schedule.tk, schedule.p, schedule.n_steps
        v = ca.MX.sym("V", x0.shape[0], k)
        # How the steps' starts and lengths move along each direction: (k, steps), flattened step
        # by step as fold reads its inputs.
        dh = schedule.h_tangent(v)
        dt = ca.horzcat(ca.MX(k, 1), ca.cumsum(dh.T).T[:, :-1])
        xv = step.fold(n)(
            ca.horzcat(x0, v),
            schedule.t,
            ca.reshape(dt, 1, k * n),
            schedule.h,
            ca.reshape(dh, 1, k * n),
            ca.repmat(p, 1, n),
            schedule.u,
        )
        carrier = ca.Function(f"{name}_carrier", [x0, v, tk, p], [xv])
        xv0 = ca.MX.sym("XV", x0.shape[0], k + 1)
        return ca.Function(f"{name}_carried", [xv0, tk, p], [carrier(xv0[:, 0], xv0[:, 1:], tk, p)])

    def carrier_tangent(self, name: str, step: ca.Function) -> ca.Function:
        carried = self.carried(name, step, BLOCK)
        xv, tk = ca.MX.sym("XV", self.n_y, BLOCK + 1), ca.MX.sym("tk")
        return ca.Function(name, [xv, tk, self.schedule.p], [carried(xv, tk, self.schedule.p)])


class _Schedule:
    """The steps of one carrier period from the state x0 sampled at its start tk: each
    step's start time, length and bridge voltages (rows and columns by step), one RK4 step
    per piece (``_pieces``), so that no step is longer than T_c / steps."""

    def __init__(self, pieces: ca.Function | None, x0: Any, tk: Any, p: Any, t_c: float, steps: int) -> None:
        self.x0 = x0
        self.tk, self.p = tk, p
        self.pieces = pieces
        if pieces is None:
            self.h = ca.MX(ca.DM.ones(1, steps) * (t_c / steps))
            self.u = ca.MX(0, steps)
        else:
            self.h, self.u = pieces(x0, tk, p)
        self.n_steps = self.h.shape[1]
        self.t = tk + ca.horzcat(ca.MX(1, 1), ca.cumsum(self.h.T).T[:, :-1])

    def h_tangent(self, v: Any) -> Any:
        """How the step lengths move along the k columns of v: (k, steps). Written as one SX
        function, its C is a fifth of the forward derivative CasADi derives of ``pieces``
        (which would differentiate the bridge voltages too)."""
        k = v.shape[1]
        if self.pieces is None:
            return ca.MX(k, self.n_steps)
        x, tk, p = (ca.SX.sym(name, *self.pieces.size_in(i)) for i, name in enumerate(("x", "tk", "p")))
        directions = ca.SX.sym("V", x.shape[0], k)
        h = self.pieces(x, tk, p)[0]
        tangent = ca.Function(f"h_tangent_{k}", [x, tk, p, directions], [ca.jtimes(h.T, x, directions).T])
        return tangent(self.x0, self.tk, self.p, v)


def _pieces(ode: Ode, half_dc: list[float], t_c: float, steps: int) -> ca.Function:
    """(x0, tk, p) -> (the durations of the pieces of a carrier period sampled at tk, the bridge voltages
    (alpha, beta per switched unit) on each). The first half is cut at every leg's rising
    instant and at the grid j T_c / steps up to T_c / 2, so that no piece is longer than
    T_c / steps; the second half is its mirror (the legs fall where they rose)."""
    x, tk, p = ca.SX.sym("x", ode.n_x), ca.SX.sym("tk"), ca.SX.sym("p", ode.n_p)
    ref = ode.reference(tk, x, p)
    on = rise_delays(ref, half_dc, t_c)
    grid = [j * t_c / steps for j in range(1, (steps + 1) // 2)] + [t_c / 2]
    cuts = merged(sorted_network(on), grid)
    first = [cuts[0]] + [cuts[j + 1] - cuts[j] for j in range(len(cuts) - 1)]
    # Piece j of the first half runs from cuts[j-1] to cuts[j]: a leg is up once its instant is past.
    level_columns = []
    for j in range(len(cuts)):
        legs = [ca.if_else(instant <= cuts[j - 1], 1.0, -1.0) if j > 0 else -1.0 for instant in on]
        level_columns.append(bridge_column(legs, half_dc))
    durations = [*first, *first[::-1]]
    levels = level_columns + level_columns[::-1]
    return ca.Function("pieces", [x, tk, p], [ca.horzcat(*durations), ca.horzcat(*levels)])
