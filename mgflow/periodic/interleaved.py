"""The period map when the converters' carriers have phases of their own (carrier_phase_deg).

A unit whose carrier is shifted samples inside the common carrier period, and the pulse it
then makes runs into the next one: the period map needs the sample it holds. The state is
y = (x, s), s the reference each switched unit last sampled (alpha, beta), and each
carrier period is split at the units' sampling instants into segments. At a segment's
start the units that sample there take their reference from x; within it every leg is
up from its held sample's rising instant to its falling one (the pulse centred half a
carrier after the sample, as with no phase), and the segment is cut at those instants
(clipped to it) merged with the grid of T_c / steps, one RK4 step per piece. Without any
phase the carrier is one segment and this is ``period_map``'s map with s carried along;
``period_map`` keeps its own, cheaper form for that case.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from mgflow.periodic.converter import Bridges
from mgflow.periodic.period_map import (
    BLOCK,
    Ode,
    PeriodFunctions,
    _merged,
    _rk4_step,
    _rk4_tangent,
    _sorted,
    bridge_column,
    rise_delays,
)


def build_interleaved_functions(bridges: Bridges, ode: Ode, max_step_s: float) -> PeriodFunctions:
    """The period functions on y = (x, held references); as ``build_period_functions``."""
    t_c = bridges.carrier_s
    steps = max(bridges.steps_per_carrier, math.ceil(t_c / max_step_s))
    rk4 = _rk4_step(ode)
    segments = _segments(bridges)
    pieces = [_segment_pieces(ode, bridges, j, segments, steps) for j in range(len(segments))]
    n_y = ode.n_x + ode.n_u
    y0, t0, p = ca.MX.sym("y0", n_y), ca.MX.sym("t0"), ca.MX.sym("p", ode.n_p)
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
    window = ca.Function("window", [y0, t0, p], [y])
    window_record = ca.Function(
        "window_record", [y0, t0, p], [y, ca.horzcat(*ends), ca.horzcat(*levels), ca.horzcat(*outputs)]
    )
    starts = t_c * ca.DM(np.arange(bridges.m_f)).T
    repeated = ca.repmat(p, 1, bridges.m_f)
    _, *recorded = window_record.mapaccum("record", bridges.m_f)(y0, starts, repeated)
    n_steps = int(sum(segment.size2_out(1) for segment in pieces))
    return PeriodFunctions(
        period=ca.Function("period", [y0, p], [window.fold(bridges.m_f)(y0, starts, repeated)]),
        tangent=_tangent("tangent", rk4, pieces, segments, bridges, n_y, ode, 1),
        block_tangent=_tangent("block_tangent", rk4, pieces, segments, bridges, n_y, ode, BLOCK),
        record=ca.Function("record", [y0, p], recorded),
        steps_per_period=n_steps * bridges.m_f,
        steps_per_carrier=steps,
    )


def _segments(bridges: Bridges) -> list[tuple[float, float]]:
    """The carrier period split at the switched units' sampling instants (s from its start)."""
    cuts = sorted({0.0, *bridges.switched_offsets_s})
    return list(zip(cuts, [*cuts[1:], bridges.carrier_s], strict=True))


def _segment_pieces(ode: Ode, bridges: Bridges, j: int, segments: list[tuple[float, float]], steps: int) -> ca.Function:
    """(y, t0, p) -> (the held references after the samples at segment j's start, the
    durations of its pieces, the bridge voltages on each) for the carrier period from t0."""
    t_c, (start, end) = bridges.carrier_s, segments[j]
    offsets = bridges.switched_offsets_s
    half_dc = [h for h, s in zip(bridges.half_dc_pu, bridges.switched, strict=True) if s]
    y, t0, p = ca.SX.sym("y", ode.n_x + ode.n_u), ca.SX.sym("t0"), ca.SX.sym("p", ode.n_p)
    x, s = y[: ode.n_x], y[ode.n_x :]
    reference = ode.reference(t0 + start, x, p)
    held = ca.vertcat(
        *[reference[2 * i : 2 * i + 2] if o == start else s[2 * i : 2 * i + 2] for i, o in enumerate(offsets)]
    )
    legs: list[tuple[Any, Any]] = []
    cuts: list[Any] = []
    delays = rise_delays(held, half_dc, t_c)
    for i in range(len(half_dc)):
        # the unit's last sample: at its offset in this carrier period, or in the one before
        sample = offsets[i] if offsets[i] <= start else offsets[i] - t_c
        for a in delays[3 * i : 3 * i + 3]:
            rise, fall = sample + a, sample + t_c - a
            legs.append((rise, fall))
            # a rise lies in [sample, sample + T_c / 2], a fall in the half after
            if sample < end and sample + t_c / 2 > start:
                cuts.append(ca.fmin(ca.fmax(rise, start), end))
            if sample + t_c / 2 < end and sample + t_c > start:
                cuts.append(ca.fmin(ca.fmax(fall, start), end))
    grid = [k * t_c / steps for k in range(1, steps) if start < k * t_c / steps < end] + [end]
    merged = _merged(_sorted(cuts), grid) if cuts else [ca.SX(g) for g in grid]
    piece_starts = [ca.SX(start), *merged[:-1]]
    durations = [b - a for a, b in zip(piece_starts, merged, strict=True)]
    columns = [
        bridge_column(
            [ca.if_else(ca.logic_and(rise <= begin, fall > begin), 1.0, -1.0) for rise, fall in legs], half_dc
        )
        for begin in piece_starts
    ]
    return ca.Function(f"segment_{j}", [y, t0, p], [held, ca.horzcat(*durations), ca.horzcat(*columns)])


def _tangent(
    name: str,
    rk4: ca.Function,
    pieces: list[ca.Function],
    segments: list[tuple[float, float]],
    bridges: Bridges,
    n_y: int,
    ode: Ode,
    k: int,
) -> ca.Function:
    """(y0, p, V) -> (y(T), Phi V) for V of k columns, forward AD at the level of one RK4
    step as in ``period_map``; each segment's samples and step lengths differentiated as
    one SX function of y."""
    step = _rk4_tangent(rk4, k)
    yv0, t0, p = ca.MX.sym("YV", n_y, k + 1), ca.MX.sym("t0"), ca.MX.sym("p", ode.n_p)
    yv = yv0
    for (start, _), segment in zip(segments, pieces, strict=True):
        held_and_steps = _segment_tangent(segment, n_y, ode.n_p, k)
        held, d_held, h, dh, u = held_and_steps(yv[:, 0], t0, p, yv[:, 1:])
        n = h.shape[1]
        t = t0 + start + ca.horzcat(ca.MX(1, 1), ca.cumsum(h.T).T[:, :-1])
        dt = ca.horzcat(ca.MX(k, 1), ca.cumsum(dh.T).T[:, :-1])
        xv = step.fold(n)(
            yv[: ode.n_x, :], t, ca.reshape(dt, 1, k * n), h, ca.reshape(dh, 1, k * n), ca.repmat(p, 1, n), u
        )
        yv = ca.vertcat(xv, ca.horzcat(held, d_held))
    window = ca.Function(f"{name}_window", [yv0, t0, p], [yv])
    y0, v = ca.MX.sym("y0", n_y), ca.MX.sym("V", n_y, k)
    starts = bridges.carrier_s * ca.DM(np.arange(bridges.m_f)).T
    yv_t = window.fold(bridges.m_f)(ca.horzcat(y0, v), starts, ca.repmat(p, 1, bridges.m_f))
    return ca.Function(name, [y0, p, v], [yv_t[:, 0], yv_t[:, 1:]])


def _segment_tangent(segment: ca.Function, n_y: int, n_p: int, k: int) -> ca.Function:
    """(y, t0, p, V) -> (held, its derivative along V, durations, theirs (k x pieces), levels)."""
    y, t0, p, v = ca.SX.sym("y", n_y), ca.SX.sym("t0"), ca.SX.sym("p", n_p), ca.SX.sym("V", n_y, k)
    held, h, u = segment(y, t0, p)
    return ca.Function(
        f"{segment.name()}_tangent_{k}",
        [y, t0, p, v],
        [held, ca.jtimes(held, y, v), h, ca.jtimes(h.T, y, v).T, u],
    )
