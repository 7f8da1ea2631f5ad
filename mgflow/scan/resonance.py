"""Resonances of a driving-point impedance: each local maximum of |Z(f)| on the grid is a
parallel resonance, each local minimum a series one, refined to the zero of its slope
(``_refined``); its quality factor is f0 over the width between the two
frequencies where |Z| is the peak's over sqrt(2) (a valley's times sqrt(2)), found by
bisection from the refined extremum outwards along the grid (nan where that level is not
reached inside the scan)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from mgflow.devices import switching_bands as switching_bands  # the scan's, re-exported
from mgflow.network import FloatArray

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


Magnitudes = Callable[[FloatArray], FloatArray]  # |Z| at each of some frequencies


def resonances(bus: str, f_hz: FloatArray, z_abs: FloatArray, magnitudes: Magnitudes) -> list[Resonance]:
    """Every interior extremum of |Z| on the grid, refined with ``magnitudes``."""

    def magnitude(f: float) -> float:
        return float(magnitudes(np.array([f]))[0])

    found = []
    for k in range(1, len(f_hz) - 1):
        peak = z_abs[k] > z_abs[k - 1] and z_abs[k] >= z_abs[k + 1]
        valley = z_abs[k] < z_abs[k - 1] and z_abs[k] <= z_abs[k + 1]
        if not (peak or valley):
            continue

        def objective(log_f: FloatArray, sign: float = -1.0 if peak else 1.0) -> FloatArray:
            return sign * magnitudes(np.exp(log_f))

        log_f = _refined(objective, math.log(f_hz[k - 1]), math.log(f_hz[k + 1]))
        f0 = math.exp(log_f)
        z0 = magnitude(f0)
        level = z0 / math.sqrt(2.0) if peak else z0 * math.sqrt(2.0)
        # from the refined extremum, not its grid point: on a coarse grid a sharp peak's
        # nearest grid value can lie below the half-power level itself
        below, above = f_hz < f0, f_hz > f0
        low = _crossing(np.r_[f0, f_hz[below][::-1]], np.r_[z0, z_abs[below][::-1]], level, magnitude)
        high = _crossing(np.r_[f0, f_hz[above]], np.r_[z0, z_abs[above]], level, magnitude)
        found.append(Resonance(bus, "parallel" if peak else "series", f0, z0, _quality(f0, low, high)))
    return found


def _quality(f0: float, low: float | None, high: float | None) -> float:
    """f0 over the half-power width: nan where a crossing is outside the scan, inf where the
    width is below the crossings' resolution (a pole, such as a droop island's at f1)."""
    if low is None or high is None:
        return math.nan
    return f0 / (high - low) if high > low else math.inf


def _refined(objective: Magnitudes, low: float, high: float) -> float:
    """The extremum in log f between two grid points: the zero of the slope's central
    difference, which places it to about eps / SLOPE_STEP (a search on the values alone
    places it to about sqrt(eps) of the curvature's scale only). Where the slope does not
    change sign across the bracket (two extrema in one grid step), Brent's search on the
    values first narrows it."""

    def slope(log_f: float) -> float:
        ahead, behind = objective(np.array([log_f + SLOPE_STEP, log_f - SLOPE_STEP]))
        return float(ahead - behind)

    a, b = low + SLOPE_STEP, high - SLOPE_STEP
    if slope(a) * slope(b) >= 0.0:
        coarse = float(
            scipy.optimize.minimize_scalar(
                lambda u: float(objective(np.array([u]))[0]),
                bounds=(low, high),
                method="bounded",
                options={"xatol": REFINE_RTOL},
            ).x
        )
        a, b = max(low, coarse - SLOPE_BRACKET), min(high, coarse + SLOPE_BRACKET)
        if slope(a) * slope(b) >= 0.0:
            return coarse
    return float(scipy.optimize.brentq(slope, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps))


def _crossing(f_hz: FloatArray, z_abs: FloatArray, level: float, magnitude: Callable[[float], float]) -> float | None:
    """The first frequency along f_hz (away from the extremum at f_hz[0]) where |Z| crosses
    level, by bisection in its bracket."""
    for j in range(1, len(f_hz)):
        if (z_abs[j] - level) * (z_abs[0] - level) <= 0.0:
            a, b = sorted((float(f_hz[j - 1]), float(f_hz[j])))
            return float(scipy.optimize.brentq(lambda f: magnitude(f) - level, a, b, rtol=CROSSING_RTOL))
    return None


def near(order: float, bands: list[tuple[int, int]], tolerance: float) -> list[int]:
    """The band orders within ``tolerance`` (relative) of a resonance's order."""
    return [h for _, h in bands if abs(order - h) <= tolerance * h]


def log_grid(f_min_hz: float, f_max_hz: float, points: int) -> FloatArray:
    return np.asarray(np.geomspace(f_min_hz, f_max_hz, points), dtype=float)
