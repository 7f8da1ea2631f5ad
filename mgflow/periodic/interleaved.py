"""The period map when the converters' carriers have phases of their own (carrier_phase_deg),
or follow their own units' angles (a droop island: synchronous PWM).

A unit whose carrier is shifted samples inside the common carrier period, and the pulse it
then makes runs into the next one: the period map needs the sample it holds. The state is
y = (x, s), s the reference each switched unit last sampled (alpha, beta), and each
carrier period is split at the units' sampling slots into segments. At a segment's start
the units that sample there take their reference; within it every leg is up from its held
sample's rising instant to its falling one (the pulse centred half a carrier after the
sample, as with no phase), and the segment is cut at those instants (clipped to it) merged
with the grid of T_c / steps, one RK4 step per piece (``SegmentedCarrier``, the carrier
window ``period_map.build_period_functions`` folds over a period). Without any phase or lock
the carrier is one segment and this is the common carrier's map with s carried along; the
builder takes its cheaper mirrored window (``period_map.CommonCarrier``) for that case.

In a droop island the map's time is the first unit's angle over omega* and every other
unit's carrier runs on its own angle over omega*, its own time: its peaks are fixed instants
of its own time, its edges a rise delay from them. Each segment maps a unit's own time to
the map's time by the line through the segment's start (its lag and its rate there,
``Ode.lock``), so its samples and edges move with its angle and its pulses' widths with its
frequency. The segments stay at slots fixed where the sampling is read (``locked_sampling``)
and a locked unit samples the state carried from its slot to its own instant by one RK4
step, exact while no leg switches in between: a unit's legs are down around its own
sample, and a unit shares another's slot only where every unit's legs are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from mgflow.converters import Bridges
from mgflow.network import FloatArray
from mgflow.periodic.steps import BLOCK, bridge_column, merged, rise_delays, sorted_network

if TYPE_CHECKING:
    from mgflow.periodic.period_map import Ode

QUIET_SHARE = 0.8  # a locked unit samples at another's instant only within this share of the
# time every unit's legs are down around its sample (the modulation moves it)
MARGIN = 0.01  # carrier periods a locked unit's sample may move from where the sampling was read


@dataclass(frozen=True)
class Sampling:
    """Where each switched unit samples in a carrier period (s from its start): at its slot,
    a segment's start; a locked unit's carrier peak is at slot + shift of its own time (so
    at slot + (shift + lag) / rate of the map's); ``nominal_s`` is where each samples at the
    point the sampling was read at."""

    slot_s: tuple[float, ...]
    shift_s: tuple[float, ...]
    nominal_s: tuple[float, ...]
    locked: tuple[bool, ...]


def fixed_sampling(bridges: Bridges) -> Sampling:
    """Every unit at its carrier's phase (``carrier_phase_deg``)."""
    offsets = tuple(bridges.switched_offsets_s)
    return Sampling(offsets, (0.0,) * len(offsets), offsets, (False,) * len(offsets))


def locked_sampling(bridges: Bridges, ode: Ode, x: FloatArray, p: FloatArray) -> Sampling:
    """The sampling of a droop island whose units lock their carriers to their own angles,
    read on the steady rotation through x: a locked unit samples where its angle puts it
    (its carrier's phase, later by its lag), at the slot of another unit if every unit's
    legs are quiet (down, around its own sample) between the two instants, else at a slot
    of its own."""
    fixed = fixed_sampling(bridges)
    if ode.lock is None:
        return fixed
    t_c = bridges.carrier_s
    lags = np.asarray(ode.lock(0.0, x, p)[0], dtype=float).ravel()
    reference = np.asarray(ode.reference(0.0, x, p), dtype=float).ravel()
    half_dc = [h for h, s in zip(bridges.half_dc_pu, bridges.switched, strict=True) if s]
    # the legs rise (1 - m) T_c / 4 after the sample and fell as long before it
    quiet = [
        QUIET_SHARE * (1.0 - min(1.0, math.hypot(*reference[2 * k : 2 * k + 2]) / h)) * t_c / 4.0
        for k, h in enumerate(half_dc)
    ]
    samples = [(o + lag) % t_c for o, lag in zip(fixed.nominal_s, lags, strict=True)]
    slots = [o if not locked else math.nan for o, locked in zip(fixed.slot_s, ode.locked, strict=True)]
    # the sample may move by the margin before the map is built anew
    quiet = [q - MARGIN * t_c for q in quiet]
    for i, locked in enumerate(ode.locked):
        if locked:
            shared = [b for b in dict.fromkeys(slots) if _quiet_between(b, samples[i], samples, quiet, t_c)]
            slots[i] = shared[0] if shared else samples[i]
    deviations = [_wrapped(o - b, t_c) for o, b in zip(samples, slots, strict=True)]
    return Sampling(
        tuple(slots),
        tuple(d - lag if locked else 0.0 for d, lag, locked in zip(deviations, lags, ode.locked, strict=True)),
        tuple(b + d for b, d in zip(slots, deviations, strict=True)),
        ode.locked,
    )


def lock_drift_s(plan: Sampling, ode: Ode, x: FloatArray, p: FloatArray) -> float:
    """How far the locked units' samples are at x from where ``plan`` has them (the largest,
    s): beyond MARGIN carrier periods the map no longer follows their carriers."""
    if ode.lock is None or not any(plan.locked):
        return 0.0
    lag, rate = (np.asarray(v, dtype=float).ravel() for v in ode.lock(0.0, x, p))
    return max(
        abs(float((plan.shift_s[i] + lag[i]) / rate[i]) - (plan.nominal_s[i] - plan.slot_s[i]))
        for i, locked in enumerate(plan.locked)
        if locked
    )


def _quiet_between(a: float, b: float, samples: list[float], quiet: list[float], t_c: float) -> bool:
    return not math.isnan(a) and all(
        max(_circular(a, o, t_c), _circular(b, o, t_c)) < q for o, q in zip(samples, quiet, strict=True)
    )


def _circular(a: float, b: float, t_c: float) -> float:
    return abs(_wrapped(a - b, t_c))


def _wrapped(d: float, t_c: float) -> float:
    """d to (-T_c / 2, T_c / 2]."""
    return d - t_c * math.ceil(d / t_c - 0.5)


class SegmentedCarrier:
    """The carrier window on y = (x, held references), cut at the units' slots (``plan``)
    into segments; each segment's samples taken at its start, its pieces integrated by RK4
    (``period_map.CarrierWindow``)."""

    def __init__(self, bridges: Bridges, ode: Ode, rk4: ca.Function, steps: int, plan: Sampling) -> None:
        t_c = bridges.carrier_s
        self.segments = segments = _segments(t_c, plan)
        self.pieces = pieces = [
            _segment_pieces(ode, rk4, bridges, plan, segments, j, steps) for j in range(len(segments))
        ]
        self.ode, self.n_y, self.n_p = ode, ode.n_x + ode.n_u, ode.n_p
        y0, t0, p = ca.MX.sym("y0", self.n_y), ca.MX.sym("t0"), ca.MX.sym("p", ode.n_p)
        y, ends, levels, outputs = y0, [], [], []
        for j, ((start, _), segment) in enumerate(zip(segments, pieces, strict=True)):
            held, h, u = segment(y, t0, p)
            n = h.shape[1]
            t = t0 + start + ca.horzcat(ca.MX(1, 1), ca.cumsum(h.T).T[:, :-1])
            xs = rk4.mapaccum(f"steps_{j}", n)(y[: ode.n_x], t, h, ca.repmat(p, 1, n), u)
            ends.append(t + h)
            levels.append(u)
            outputs.append(ode.outputs.map(n)(t + h, xs, ca.repmat(p, 1, n)))
            y = ca.vertcat(xs[:, -1], held)
        self.carrier = ca.Function("window", [y0, t0, p], [y])
        self.carrier_record = ca.Function(
            "window_record", [y0, t0, p], [y, ca.horzcat(*ends), ca.horzcat(*levels), ca.horzcat(*outputs)]
        )
        self.n_steps = int(sum(segment.size2_out(1) for segment in pieces))

    def carried(self, name: str, step: ca.Function, k: int) -> ca.Function:
        """([y, V], t0, p) -> [its end, V carried], each step's directions carried by
        ``step``; each segment's samples and step lengths differentiated as one SX
        function of y."""
        ode, n_y = self.ode, self.n_y
        yv0, t0, p = ca.MX.sym("YV", n_y, k + 1), ca.MX.sym("t0"), ca.MX.sym("p", ode.n_p)
        yv = yv0
        for (start, _), segment in zip(self.segments, self.pieces, strict=True):
            held_and_steps = _segment_tangent(segment, n_y, ode.n_p, k)
            held, d_held, h, dh, u = held_and_steps(yv[:, 0], t0, p, yv[:, 1:])
            n = h.shape[1]
            t = t0 + start + ca.horzcat(ca.MX(1, 1), ca.cumsum(h.T).T[:, :-1])
            dt = ca.horzcat(ca.MX(k, 1), ca.cumsum(dh.T).T[:, :-1])
            xv = step.fold(n)(
                yv[: ode.n_x, :], t, ca.reshape(dt, 1, k * n), h, ca.reshape(dh, 1, k * n), ca.repmat(p, 1, n), u
            )
            yv = ca.vertcat(xv, ca.horzcat(held, d_held))
        return ca.Function(f"{name}_window", [yv0, t0, p], [yv])

    def carrier_tangent(self, name: str, step: ca.Function) -> ca.Function:
        return self.carried(name, step, BLOCK)


def _segments(t_c: float, plan: Sampling) -> list[tuple[float, float]]:
    """The carrier period split at the switched units' slots (s from its start)."""
    cuts = sorted({0.0, *plan.slot_s})
    return list(zip(cuts, [*cuts[1:], t_c], strict=True))


def _segment_pieces(
    ode: Ode,
    rk4: ca.Function,
    bridges: Bridges,
    plan: Sampling,
    segments: list[tuple[float, float]],
    index: int,
    steps: int,
) -> ca.Function:
    """(y, t0, p) -> (the held references after the samples at the segment's start, the
    durations of its pieces, the bridge voltages on each) for the carrier period from t0."""
    t_c, (start, end) = bridges.carrier_s, segments[index]
    half_dc = [h for h, s in zip(bridges.half_dc_pu, bridges.switched, strict=True) if s]
    y, t0, p = ca.SX.sym("y", ode.n_x + ode.n_u), ca.SX.sym("t0"), ca.SX.sym("p", ode.n_p)
    x, held = y[: ode.n_x], y[ode.n_x :]
    now = [i for i, slot in enumerate(plan.slot_s) if slot == start]
    clocks = _OwnClocks(ode, plan, t0, start, x, p)

    def legs(values: Any, quiet: list[int]) -> list[tuple[Any, Any]]:
        """Each leg's rise and fall about its unit's last sample (those of ``quiet``: down)."""
        delays = rise_delays(values, half_dc, t_c)
        out = []
        for i, slot in enumerate(plan.slot_s):
            # the unit's last peak, in its own time: this carrier period's, or the one before
            peak = slot + plan.shift_s[i] - (0.0 if slot <= start else t_c)
            for a in delays[3 * i : 3 * i + 3]:
                edges = (clocks.at(i, peak + a), clocks.at(i, peak + t_c - a))
                out.append((ca.SX(math.inf), ca.SX(math.inf)) if i in quiet else edges)
        return out

    # the bridge voltages at the slot carry the state to the locked units' instants
    locked_now = any(plan.locked[i] for i in now)
    before = bridge_column(_levels(legs(held, now), ca.SX(start)), half_dc) if locked_now else None
    sampled = _sample(ode, rk4, now, clocks, held, before)
    pulses = legs(sampled, [])
    cuts: list[Any] = []
    for i, nominal in enumerate(plan.nominal_s):
        sample = nominal if plan.slot_s[i] <= start else nominal - t_c
        margin = MARGIN * t_c if plan.locked[i] else 0.0
        for rise, fall in pulses[3 * i : 3 * i + 3]:
            # a rise lies in [sample, sample + T_c / 2], a fall in the half after
            if sample - margin < end and sample + t_c / 2 + margin > start:
                cuts.append(ca.fmin(ca.fmax(rise, start), end))
            if sample + t_c / 2 - margin < end and sample + t_c + margin > start:
                cuts.append(ca.fmin(ca.fmax(fall, start), end))
    grid = [k * t_c / steps for k in range(1, steps) if start < k * t_c / steps < end] + [end]
    merged_cuts = merged(sorted_network(cuts), grid) if cuts else [ca.SX(g) for g in grid]
    piece_starts = [ca.SX(start), *merged_cuts[:-1]]
    durations = [b - a for a, b in zip(piece_starts, merged_cuts, strict=True)]
    columns = [bridge_column(_levels(pulses, begin), half_dc) for begin in piece_starts]
    return ca.Function(f"segment_{index}", [y, t0, p], [sampled, ca.horzcat(*durations), ca.horzcat(*columns)])


class _OwnClocks:
    """Each switched unit's own time (its angle over omega*, counted from the window's start
    t0) mapped to the map's time within a segment, by the line through the segment's start:
    its lag and its rate there. The identity for a unit whose carrier is the clock's."""

    def __init__(self, ode: Ode, plan: Sampling, t0: Any, start: float, x: Any, p: Any) -> None:
        self.plan, self.t0, self.start, self.x, self.p = plan, t0, start, x, p
        clocks: tuple[Any, Any] = ode.lock(t0 + start, x, p) if ode.lock is not None else (None, None)
        self.lag, self.rate = clocks

    def at(self, unit: int, own_s: Any) -> Any:
        """The map's time (from t0) at which the unit's own time is ``own_s``."""
        if not self.plan.locked[unit]:
            return own_s
        assert self.lag is not None and self.rate is not None
        return self.start + (own_s - self.start + self.lag[unit]) / self.rate[unit]


def _levels(legs: list[tuple[Any, Any]], begin: Any) -> list[Any]:
    return [ca.if_else(ca.logic_and(rise <= begin, fall > begin), 1.0, -1.0) for rise, fall in legs]


def _sample(ode: Ode, rk4: ca.Function, now: list[int], clocks: _OwnClocks, held: Any, bridge: Any) -> Any:
    """The held references with the samples of the units ``now`` taken: at the slot, or a
    locked unit's at its own peak, the state carried there from the slot by one RK4 step on
    the bridge voltages at the slot (every leg is quiet in between, ``locked_sampling``)."""
    updated = ca.SX(held)
    t = clocks.t0 + clocks.start
    fixed = [i for i in now if not clocks.plan.locked[i]]
    if fixed:
        reference = ode.reference(t, clocks.x, clocks.p)
        for i in fixed:
            updated[2 * i : 2 * i + 2] = reference[2 * i : 2 * i + 2]
    for i in now:
        if clocks.plan.locked[i]:
            step = clocks.at(i, clocks.start + clocks.plan.shift_s[i]) - clocks.start
            x_then = rk4(clocks.x, t, step, clocks.p, bridge)
            updated[2 * i : 2 * i + 2] = ode.reference(t + step, x_then, clocks.p)[2 * i : 2 * i + 2]
    return updated


def _segment_tangent(segment: ca.Function, n_y: int, n_p: int, k: int) -> ca.Function:
    """(y, t0, p, V) -> (held, its derivative along V, durations, theirs (k x pieces), levels)."""
    y, t0, p, v = ca.SX.sym("y", n_y), ca.SX.sym("t0"), ca.SX.sym("p", n_p), ca.SX.sym("V", n_y, k)
    held, h, u = segment(y, t0, p)
    return ca.Function(
        f"{segment.name()}_tangent_{k}",
        [y, t0, p, v],
        [held, ca.jtimes(held, y, v), h, ca.jtimes(h.T, y, v).T, u],
    )
