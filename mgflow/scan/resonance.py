"""Resonances of a driving-point impedance: each local maximum of |Z(f)| on the grid is a
parallel resonance, each local minimum a series one, refined to the zero of its slope
(``_refined``); its quality factor is f0 over the width between the two
frequencies where |Z| is the peak's over sqrt(2) (a valley's times sqrt(2)), found in
their brackets from the refined extremum outwards along the grid (nan where that level is
not reached inside the scan). Every resonance of every bus is refined at once
(``roots``): each step evaluates |Z| at all their next points in one call."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from mgflow.devices import switching_bands as switching_bands  # the scan's, re-exported
from mgflow.network import FloatArray, IntArray
from mgflow.scan.roots import Batched, roots

REFINE_RTOL = 1e-11  # of the resonance frequency: far inside the 0.1 %, and cheap
SLOPE_STEP = 1e-6  # in log f: the central difference's half-step (truncation ~1e-12, round-off ~1e-10)
SLOPE_BRACKET = 1e-5  # in log f: around the value search's extremum, far beyond its error
CROSSING_RTOL = 1e-10  # of the half-power frequencies: Q to about 1e-9 of itself at Q 10


@dataclass(frozen=True)
class Resonance:
    bus: str
    kind: str  # parallel (a peak of |Z|) or series (a valley)
    f_hz: float
    z_ohm: float
    quality: float


PairMagnitudes = Batched  # |Z| at f[j] of the grid's column c[j], for every j in one call


@dataclass(frozen=True)
class _Candidates:
    """The grid's interior extrema: column, grid index and kind of each."""

    column: IntArray
    index: IntArray
    peak: NDArray[np.bool_]


def resonances(
    buses: Sequence[str], f_hz: FloatArray, z_abs: FloatArray, magnitudes: PairMagnitudes
) -> list[Resonance]:
    """Every interior extremum of |Z| on the grid (``z_abs``: frequencies by columns, one a
    bus), refined with ``magnitudes``, bus by bus in grid order. All the resonances are
    refined together: each step of the refinement is one call for all of them."""
    found = _candidates(z_abs)
    if not len(found.column):
        return []
    f0 = _refined(found, f_hz, magnitudes)
    z0 = magnitudes(f0, found.column)
    level = np.where(found.peak, z0 / math.sqrt(2.0), z0 * math.sqrt(2.0))
    low, high = _crossings(found, f_hz, z_abs, f0, z0, level, magnitudes)
    return [
        Resonance(
            buses[found.column[j]],
            "parallel" if found.peak[j] else "series",
            float(f0[j]),
            float(z0[j]),
            _quality(float(f0[j]), low[j], high[j]),
        )
        for j in range(len(f0))
    ]


def _candidates(z_abs: FloatArray) -> _Candidates:
    middle, before, after = z_abs[1:-1], z_abs[:-2], z_abs[2:]
    peak = (middle > before) & (middle >= after)
    valley = (middle < before) & (middle <= after)
    column, index = np.nonzero((peak | valley).T)  # column-major: bus by bus, in grid order
    return _Candidates(column, index + 1, peak.T[column, index])


def _quality(f0: float, low: float | None, high: float | None) -> float:
    """f0 over the half-power width: nan where a crossing is outside the scan, inf where the
    width is below the crossings' resolution (a pole, such as a droop island's at f1)."""
    if low is None or high is None:
        return math.nan
    return f0 / (high - low) if high > low else math.inf


def _refined(found: _Candidates, f_hz: FloatArray, magnitudes: PairMagnitudes) -> FloatArray:
    """Each extremum in log f between its two grid neighbours: the zero of the slope's
    central difference, which places it to about eps / SLOPE_STEP (a search on the values
    alone places it to about sqrt(eps) of the curvature's scale only), to REFINE_RTOL.
    Where the slope does not change sign across the bracket (two extrema in one grid step),
    Brent's search on the values first narrows it."""
    sign = np.where(found.peak, -1.0, 1.0)  # the objective sign |Z|: a minimum at each

    def objective(log_f: FloatArray, which: IntArray) -> FloatArray:
        return np.asarray(sign[which] * magnitudes(np.exp(log_f), found.column[which]), dtype=float)

    def slope(log_f: FloatArray, which: IntArray) -> FloatArray:
        ahead, behind = np.split(objective(np.r_[log_f + SLOPE_STEP, log_f - SLOPE_STEP], np.r_[which, which]), 2)
        return np.asarray(ahead - behind, dtype=float)

    everyone = np.arange(len(found.column))
    low, high = np.log(f_hz[found.index - 1]), np.log(f_hz[found.index + 1])
    a, b = low + SLOPE_STEP, high - SLOPE_STEP
    s_a, s_b = np.split(slope(np.r_[a, b], np.r_[everyone, everyone]), 2)
    log_f = np.full(len(a), np.nan)
    for j in np.flatnonzero(s_a * s_b >= 0.0):
        a[j], b[j], s_a[j], s_b[j], log_f[j] = _narrowed(low[j], high[j], int(j), objective, slope)
    rows = np.flatnonzero(np.isnan(log_f))
    if len(rows):
        log_f[rows] = roots(
            lambda u, k: slope(u, rows[k]), a[rows], b[rows], s_a[rows], s_b[rows], np.full(len(rows), REFINE_RTOL / 2)
        )
    return np.asarray(np.exp(log_f), dtype=float)


def _narrowed(
    low: float, high: float, j: int, objective: PairMagnitudes, slope: PairMagnitudes
) -> tuple[float, float, float, float, float]:
    """Two extrema in one grid step: the bracket of SLOPE_BRACKET around the values'
    minimum (Brent's search), the slope at its ends and nan; or, where the slope still does
    not change sign there, that minimum itself in the last place."""
    which = np.array([j, j])
    coarse = float(
        scipy.optimize.minimize_scalar(
            lambda u: float(objective(np.array([u]), which[:1])[0]),
            bounds=(low, high),
            method="bounded",
            options={"xatol": REFINE_RTOL},
        ).x
    )
    a, b = max(low, coarse - SLOPE_BRACKET), min(high, coarse + SLOPE_BRACKET)
    s_a, s_b = slope(np.array([a, b]), which)
    return a, b, float(s_a), float(s_b), coarse if s_a * s_b >= 0.0 else math.nan


def _crossings(
    found: _Candidates,
    f_hz: FloatArray,
    z_abs: FloatArray,
    f0: FloatArray,
    z0: FloatArray,
    level: FloatArray,
    magnitudes: PairMagnitudes,
) -> tuple[list[float | None], list[float | None]]:
    """Each resonance's half-power frequencies below and above it (None where |Z| does not
    reach the level inside the scan): the first crossing along the grid away from the
    refined extremum (not its grid point: on a coarse grid a sharp peak's nearest grid
    value can lie below the half-power level itself), to CROSSING_RTOL of itself."""
    brackets: list[tuple[int, int, float, float, float, float]] = []  # (side, j, a, b, |Z|(a), |Z|(b))
    for j, column in enumerate(found.column):
        below, above = f_hz < f0[j], f_hz > f0[j]
        sides = (
            (np.r_[f0[j], f_hz[below][::-1]], np.r_[z0[j], z_abs[below, column][::-1]]),
            (np.r_[f0[j], f_hz[above]], np.r_[z0[j], z_abs[above, column]]),
        )
        for side, (f, z) in enumerate(sides):
            crossed = np.flatnonzero((z[1:] - level[j]) * (z[0] - level[j]) <= 0.0)
            if len(crossed):
                k = int(crossed[0]) + 1
                brackets.append((side, j, float(f[k - 1]), float(f[k]), float(z[k - 1]), float(z[k])))
    found_at: tuple[list[float | None], list[float | None]] = ([None] * len(f0), [None] * len(f0))
    if not brackets:
        return found_at
    side_of, rows = (np.array([bracket[i] for bracket in brackets], dtype=np.int64) for i in (0, 1))
    a, b, z_a, z_b = (np.array([bracket[i] for bracket in brackets]) for i in (2, 3, 4, 5))
    at = roots(
        lambda f, k: magnitudes(f, found.column[rows[k]]) - level[rows[k]],
        a,
        b,
        z_a - level[rows],
        z_b - level[rows],
        0.5 * CROSSING_RTOL * np.minimum(a, b),
    )
    for side, row, f in zip(side_of, rows, at, strict=True):
        found_at[side][row] = float(f)
    return found_at


def near(order: float, bands: list[tuple[int, int]], tolerance: float) -> list[int]:
    """The band orders within ``tolerance`` (relative) of a resonance's order."""
    return [h for _, h in bands if abs(order - h) <= tolerance * h]


def log_grid(f_min_hz: float, f_max_hz: float, points: int) -> FloatArray:
    return np.asarray(np.geomspace(f_min_hz, f_max_hz, points), dtype=float)
