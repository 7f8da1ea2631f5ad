"""Resonances of a driving-point impedance: each local maximum of |Z(f)| on the grid is a
parallel resonance, each local minimum a series one, refined to the zero of its slope
(``_refined``); its quality factor is f0 over the width between the two
frequencies where |Z| is the peak's over sqrt(2) (a valley's times sqrt(2)), found in
their brackets from the refined extremum outwards along the grid (nan where that level is
not reached inside the scan). Every resonance of every bus is refined at once: each step
asks for Z and its exact dZ/df (one factorization a point) at all their next points in one
call, Newton-type steps on W (1 / Z at a peak, Z at a valley, smooth through the
resonance: ``roots.polished``), and ITP (``roots.roots``) where those do not settle."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from mgflow.devices import switching_bands as switching_bands  # the scan's, re-exported
from mgflow.network import ComplexArray, FloatArray, IntArray
from mgflow.scan.roots import Batched, polished, roots

REFINE_RTOL = 1e-11  # of the resonance frequency: far inside the 0.1 %, and cheap
SLOPE_BRACKET = 1e-5  # in log f: around the value search's extremum, far beyond its error
CROSSING_RTOL = 1e-10  # of the half-power frequencies: Q to about 1e-9 of itself at Q 10
MODEL_STEPS = 8  # evaluations of the model's steps before a root falls back to the bracketed search


@dataclass(frozen=True)
class Resonance:
    bus: str
    kind: str  # parallel (a peak of |Z|) or series (a valley)
    f_hz: float
    z_ohm: float
    quality: float


# (Z, dZ/df) at f[j] of the grid's column c[j], for every j in one call
PairSlopes = Callable[[FloatArray, IntArray], tuple[ComplexArray, ComplexArray]]


@dataclass(frozen=True)
class _Candidates:
    """The grid's interior extrema: column, grid index and kind of each."""

    column: IntArray
    index: IntArray
    peak: NDArray[np.bool_]


def resonances(buses: Sequence[str], f_hz: FloatArray, z: ComplexArray, slopes: PairSlopes) -> list[Resonance]:
    """Every interior extremum of |Z| on the grid (``z``: frequencies by columns, one a
    bus), refined with ``slopes``, bus by bus in grid order. All the resonances are refined
    together: each step of the refinement is one call for all of them."""
    z_abs = np.abs(z)
    found = _candidates(z_abs)
    if not len(found.column):
        return []
    curvature = _curvature(found, f_hz, z)
    f0, at_peak, z0 = _refined(found, f_hz, z, slopes, curvature)
    level = np.where(found.peak, z0 / math.sqrt(2.0), z0 * math.sqrt(2.0))
    low, high = _crossings(found, f_hz, z, f0, at_peak, level, slopes, curvature)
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


def _smooth(z: ComplexArray, dz: ComplexArray, peak: NDArray[np.bool_]) -> tuple[ComplexArray, ComplexArray]:
    """(W, dW/df) of the function that is smooth through the resonance, |W| at its minimum
    there: 1 / Z at a peak of |Z| (a zero of the driving-point admittance's magnitude's
    slope), Z itself at a valley."""
    w = np.where(peak, 1.0 / np.where(peak, z, 1.0), z)
    return w, np.where(peak, -dz * w * w, dz)


def _refined(
    found: _Candidates, f_hz: FloatArray, z: ComplexArray, slopes: PairSlopes, curvature: ComplexArray
) -> tuple[FloatArray, tuple[ComplexArray, ComplexArray], FloatArray]:
    """Each extremum between its two grid neighbours: the zero of the exact slope of |W|^2
    (``_smooth``; the same zero as the slope of |Z|), to REFINE_RTOL, by Newton's steps on
    it, W's curvature in them the grid's ``curvature``, then the secant's of the exact dW/df
    at the last two points (near the extremum |W| is small: the curvature's error slows
    them little), from the minimum of |W| on the grid's parabola through three points; the
    steps' rate taken as linear (the error after a step |d| times its ratio to the step
    before: superlinear steps only shrink faster). Returns f0, (Z, dZ/df) at the last
    point solved, within the last step d of it, and |Z(f0)|: the last point's |Z| plus half
    its slope times d (the quadratic through that slope, zero at f0), to d cubed; |Z| at the
    last point alone is off by d squared times the curvature, 2e-11 of |Z| for a last Newton
    step of 1.5e-8 f0 at Q 317. Each step is one solve a
    resonance, Z and its exact dZ/df together. Those the model's steps do not settle fall
    back to ITP on the slope of |Z| (``_bracketed``)."""
    i, column, peak = found.index, found.column, found.peak
    w_at, dw_at = _grid_parabola(found, f_hz, z, curvature)
    t = -_gauss_newton(w_at, dw_at)
    for _ in range(PARABOLA_STEPS):  # Newton's on the parabola's slope of |W|^2: no solves
        t -= _newton(w_at + (dw_at + curvature * t) * t, dw_at + 2.0 * curvature * t, curvature)
    inside = np.isfinite(t) & (f_hz[i - 1] < f_hz[i] + t) & (f_hz[i] + t < f_hz[i + 1])
    start = np.where(inside, f_hz[i] + t, f_hz[i])  # else the grid's extremum itself

    last_f, last_dw, bent = np.full(len(i), np.nan), np.zeros(len(i), dtype=complex), curvature.copy()
    last_z, last_dz = np.zeros(len(i), dtype=complex), np.zeros(len(i), dtype=complex)

    def step(f: FloatArray, k: IntArray) -> tuple[FloatArray, FloatArray]:
        last_z[k], last_dz[k] = slopes(f, column[k])
        w, dw = _smooth(last_z[k], last_dz[k], peak[k])
        # W's curvature from its exact slopes at the last two points, once there are two
        with np.errstate(divide="ignore", invalid="ignore"):
            secant = 0.5 * (dw - last_dw[k]) / (f - last_f[k])
        bent[k] = np.where(np.isfinite(secant), secant, bent[k])
        last_f[k], last_dw[k] = f, dw
        return np.real(np.conj(w) * dw), -_newton(w, dw, bent[k])

    half_width = 0.5 * REFINE_RTOL * f_hz[i - 1]
    f0, settled = polished(step, start, f_hz[i - 1], f_hz[i + 1], half_width, MODEL_STEPS, order=1.0)
    rest = np.flatnonzero(~settled)
    if len(rest):
        f0[rest] = _bracketed(found, rest, f_hz, slopes)
        last_z[rest], last_dz[rest] = slopes(f0[rest], column[rest])
        last_f[rest] = f0[rest]
    return f0, (last_z, last_dz), _magnitude_at(f0, last_f, last_z, last_dz)


def _magnitude_at(f0: FloatArray, f: FloatArray, z: ComplexArray, dz: ComplexArray) -> FloatArray:
    """|Z(f0)| from |Z| and its slope at f near the zero f0 of that slope: |Z| + s (f0 - f) / 2."""
    magnitude = np.abs(z)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(magnitude > 0, np.real(np.conj(z) * dz) / magnitude, 0.0)
    return np.asarray(magnitude + 0.5 * slope * (f0 - f))


PARABOLA_STEPS = 4  # Newton's on the grid's parabola (no solves): from its Gauss-Newton point


def _grid_parabola(
    found: _Candidates, f_hz: FloatArray, z: ComplexArray, curvature: ComplexArray
) -> tuple[ComplexArray, ComplexArray]:
    """W and dW/df at each candidate's grid point from the parabola through its three."""
    i, column = found.index, found.column
    w_at, w_after = (_smooth(z[k, column], np.zeros(len(k)), found.peak)[0] for k in (i, i + 1))
    h_after = f_hz[i + 1] - f_hz[i]
    return w_at, (w_after - w_at) / h_after - curvature * h_after


def _curvature(found: _Candidates, f_hz: FloatArray, z: ComplexArray) -> ComplexArray:
    """Half W's second derivative (``_smooth``) at each candidate, from the parabola
    through its three grid points: the models' second-order term."""
    i, column = found.index, found.column
    w_before, w_at, w_after = (_smooth(z[k, column], np.zeros(len(k)), found.peak)[0] for k in (i - 1, i, i + 1))
    h_before, h_after = f_hz[i] - f_hz[i - 1], f_hz[i + 1] - f_hz[i]
    return np.asarray(((w_after - w_at) / h_after - (w_at - w_before) / h_before) / (h_before + h_after))


def _newton(w: ComplexArray, dw: ComplexArray, curvature: ComplexArray) -> FloatArray:
    """Newton's step on the slope of |W|^2 / 2, Re(conj(W) dW), its derivative |dW|^2 +
    Re(conj(W) d2W) with d2W = 2 ``curvature``; Gauss-Newton's where that is not positive."""
    second = np.abs(dw) ** 2 + np.real(np.conj(w) * 2.0 * curvature)
    second = np.where(second > 0.0, second, np.abs(dw) ** 2)
    return np.asarray(np.real(np.conj(w) * dw) / second, dtype=float)


def _gauss_newton(w: ComplexArray, dw: ComplexArray) -> FloatArray:
    """The step to the minimum of |W + dW d| over real d: W taken as linear."""
    return np.asarray(np.real(np.conj(w) * dw) / (np.abs(dw) ** 2), dtype=float)


def _bracketed(found: _Candidates, rows: IntArray, f_hz: FloatArray, slopes: PairSlopes) -> FloatArray:
    """The extrema ``rows`` between their grid neighbours in log f: the zero of the exact
    slope of |Z| by ITP (``roots``), to REFINE_RTOL. Where the slope does not change sign
    across the bracket (two extrema in one grid step), Brent's search on the values first
    narrows it."""
    sign = np.where(found.peak, -1.0, 1.0)  # the objective sign |Z|: a minimum at each

    def objective(log_f: FloatArray, which: IntArray) -> FloatArray:
        return np.asarray(sign[which] * np.abs(slopes(np.exp(log_f), found.column[which])[0]), dtype=float)

    def slope(log_f: FloatArray, which: IntArray) -> FloatArray:
        f = np.exp(log_f)
        z, dz = slopes(f, found.column[which])
        return np.asarray(sign[which] * f * np.real(np.conj(z) * dz) / np.abs(z), dtype=float)

    index = found.index[rows]
    low, high = np.log(f_hz[index - 1]), np.log(f_hz[index + 1])
    a, b = low.copy(), high.copy()
    s_a, s_b = np.split(slope(np.r_[a, b], np.r_[rows, rows]), 2)
    log_f = np.full(len(a), np.nan)
    for j in np.flatnonzero(s_a * s_b >= 0.0):
        a[j], b[j], s_a[j], s_b[j], log_f[j] = _narrowed(low[j], high[j], int(rows[j]), objective, slope)
    left = np.flatnonzero(np.isnan(log_f))
    if len(left):
        log_f[left] = roots(
            lambda u, k: slope(u, rows[left[k]]),
            a[left],
            b[left],
            s_a[left],
            s_b[left],
            np.full(len(left), REFINE_RTOL / 2),
        )
    return np.asarray(np.exp(log_f), dtype=float)


def _narrowed(
    low: float, high: float, j: int, objective: Batched, slope: Batched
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
    z_grid: ComplexArray,
    f0: FloatArray,
    at_peak: tuple[ComplexArray, ComplexArray],
    level: FloatArray,
    slopes: PairSlopes,
    curvature: ComplexArray,
) -> tuple[list[float | None], list[float | None]]:
    """Each resonance's half-power frequencies below and above it (None where |Z| does not
    reach the level inside the scan): the first crossing along the grid away from the
    refined extremum (not its grid point: on a coarse grid a sharp peak's nearest grid
    value can lie below the half-power level itself), to CROSSING_RTOL of itself."""
    z0, z_abs = np.abs(at_peak[0]), np.abs(z_grid)
    # (side, j, a, b, |Z|(a), |Z|(b), the grid index of a (-1: a is f0), of b)
    brackets: list[tuple[int, int, float, float, float, float, int, int]] = []
    for j, column in enumerate(found.column):
        below, above = np.flatnonzero(f_hz < f0[j])[::-1], np.flatnonzero(f_hz > f0[j])
        for side, grid in enumerate((below, above)):
            f, z, index = np.r_[f0[j], f_hz[grid]], np.r_[z0[j], z_abs[grid, column]], np.r_[-1, grid]
            crossed = np.flatnonzero((z[1:] - level[j]) * (z[0] - level[j]) <= 0.0)
            if len(crossed):
                k = int(crossed[0]) + 1
                ends = (float(f[k - 1]), float(f[k]), float(z[k - 1]), float(z[k]))
                brackets.append((side, j, *ends, int(index[k - 1]), int(index[k])))
    found_at: tuple[list[float | None], list[float | None]] = ([None] * len(f0), [None] * len(f0))
    if not brackets:
        return found_at
    side_of, rows, near, far = (np.array([bracket[i] for bracket in brackets], dtype=np.int64) for i in (0, 1, 6, 7))
    a, b, z_a, z_b = (np.array([bracket[i] for bracket in brackets]) for i in (2, 3, 4, 5))
    target = np.where(found.peak[rows], 1.0 / level[rows] ** 2, level[rows] ** 2)  # |W|^2 at the crossing
    from_grid = _grid_start(f_hz, z_grid, found.column[rows], found.peak[rows], (near, far), target)
    at = _crossed(side_of, rows, found, f0, at_peak, target, slopes, curvature[rows], (a, b), from_grid)
    rest = np.flatnonzero(np.isnan(at))
    if len(rest):
        at[rest] = roots(
            lambda f, k: np.abs(slopes(f, found.column[rows[rest[k]]])[0]) - level[rows[rest[k]]],
            a[rest],
            b[rest],
            z_a[rest] - level[rows[rest]],
            z_b[rest] - level[rows[rest]],
            0.5 * CROSSING_RTOL * np.minimum(a[rest], b[rest]),
        )
    for side, row, f in zip(side_of, rows, at, strict=True):
        found_at[side][row] = float(f)
    return found_at


def _crossed(
    side_of: IntArray,
    rows: IntArray,
    found: _Candidates,
    f0: FloatArray,
    at_peak: tuple[ComplexArray, ComplexArray],
    target: FloatArray,
    slopes: PairSlopes,
    curvature: ComplexArray,
    ends: tuple[FloatArray, FloatArray],
    from_grid: FloatArray,
) -> FloatArray:
    """The crossings of |Z| with ``level`` in their brackets ``ends``, a resonance's side
    each (0 below f0): the steps to |W + dW d + c d^2|^2 = |W|'s level (``_smooth``: W
    nearly linear, c its grid ``curvature``; the linear model's root nearest, then Newton's
    on the parabola's), from the extremum's own W and dW/df, or where the crossing is a
    grid step or more away, from the grid's parabola around it (``from_grid``); nan where
    they do not settle (``polished``)."""
    peak, column = found.peak[rows], found.column[rows]
    below = side_of == 0
    w0, dw0 = (v[rows] for v in _smooth(*at_peak, found.peak))
    alpha, beta = np.abs(dw0) ** 2, np.real(np.conj(w0) * dw0)
    root = np.sqrt(np.maximum(beta * beta - alpha * (np.abs(w0) ** 2 - target), 0.0))
    linear = (-beta + np.where(below, -root, root)) / alpha
    start = f0[rows] + _on_parabola(w0, dw0, curvature, target, linear)
    low, high = np.minimum(*ends), np.maximum(*ends)
    start = np.where((from_grid > low) & (from_grid < high), from_grid, start)  # nan is neither

    def step(f: FloatArray, k: IntArray) -> tuple[FloatArray, FloatArray]:
        w, dw = _smooth(*slopes(f, column[k]), peak[k])
        gap = np.abs(w) ** 2 - target[k]
        a2, b1 = np.abs(dw) ** 2, np.real(np.conj(w) * dw)
        disc = b1 * b1 - a2 * gap
        nearest = -gap / (b1 + np.copysign(np.sqrt(np.maximum(disc, 0.0)), b1))
        d = _on_parabola(w, dw, curvature[k], target[k], np.where(disc >= 0.0, nearest, -gap / (2.0 * b1)))
        return np.where(below[k], -gap, gap), d  # negative below the crossing: |W| rises away from f0

    at, _ = polished(step, start, low, high, 0.5 * CROSSING_RTOL * low, MODEL_STEPS, order=2.0)
    return at


def _grid_start(
    f_hz: FloatArray,
    z: ComplexArray,
    column: IntArray,
    peak: NDArray[np.bool_],
    ends: tuple[IntArray, IntArray],
    target: FloatArray,
) -> FloatArray:
    """Where |W|^2 (``_smooth`` of the grid's Z in ``column``, a crossing each) reaches
    ``target`` between the grid points ``ends`` (near, far), on the parabola of W through
    them and the point beyond far (before near at the grid's end); nan where near is -1
    (the bracket starts at f0)."""
    near, far = ends
    out = np.full(len(near), np.nan)
    rows = np.flatnonzero(near >= 0)
    if not len(rows):
        return out
    n, f = near[rows], far[rows]
    beyond = np.where((2 * f - n >= 0) & (2 * f - n < len(f_hz)), 2 * f - n, 2 * n - f)
    x0, x1, x2 = f_hz[n], f_hz[f], f_hz[beyond]
    w0, w1, w2 = (_smooth(z[k, column[rows]], np.zeros(len(rows)), peak[rows])[0] for k in (n, f, beyond))
    c = ((w2 - w0) / (x2 - x0) - (w1 - w0) / (x1 - x0)) / (x2 - x1)
    dw = (w1 - w0) / (x1 - x0) - c * (x1 - x0)
    a0, a1 = np.abs(w0) ** 2, np.abs(w1) ** 2
    linear = (x1 - x0) * (target[rows] - a0) / (a1 - a0)  # |W|^2 linear between the two
    out[rows] = x0 + _on_parabola(w0, dw, c, target[rows], linear)
    return out


def _on_parabola(
    w: ComplexArray, dw: ComplexArray, curvature: ComplexArray, target: FloatArray, d: FloatArray
) -> FloatArray:
    """The step d where |W + dW d + c d^2|^2 = target, by Newton's from ``d`` (no solves);
    ``d`` itself where that does not stay finite."""
    out = np.array(d, dtype=float)
    for _ in range(PARABOLA_STEPS):
        m, dm = w + (dw + curvature * out) * out, dw + 2.0 * curvature * out
        out = out - (np.abs(m) ** 2 - target) / (2.0 * np.real(np.conj(m) * dm))
    return np.where(np.isfinite(out), out, d)


def near(order: float, bands: list[tuple[int, int]], tolerance: float) -> list[int]:
    """The band orders within ``tolerance`` (relative) of a resonance's order."""
    return [h for _, h in bands if abs(order - h) <= tolerance * h]


def log_grid(f_min_hz: float, f_max_hz: float, points: int) -> FloatArray:
    return np.asarray(np.geomspace(f_min_hz, f_max_hz, points), dtype=float)
