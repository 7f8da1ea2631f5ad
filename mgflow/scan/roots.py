"""Many bracketed roots at once, in lockstep, so that each step asks the function once for
every root still open: the ITP method (Oliveira and Takahashi 2020; ``roots``), with
bisection's worst case, and a model's Newton-type steps safeguarded by the bracket
(``polished``), fast where the function's derivative is known. The scan refines all its
resonances this way: one batched evaluation a step instead of one call a point (a call's
fixed cost, the admittance assembly, then serves every resonance)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from mgflow.network import FloatArray, IntArray

Batched = Callable[[FloatArray, IntArray], FloatArray]  # values at x[j] for the roots idx[j]

KAPPA_2 = 2.0  # ITP's superlinear exponent (the secant's order is about 1.62, below it)
SLACK_STEPS = 1  # ITP's n0: steps allowed beyond bisection's count


def roots(
    function: Batched, low: FloatArray, high: FloatArray, f_low: FloatArray, f_high: FloatArray, half_width: FloatArray
) -> FloatArray:
    """For each j, a root of ``function`` in [low[j], high[j]] (f_low and f_high its values
    there, of opposite signs or zero), to within ``half_width[j]``: the midpoint of a
    bracket at most 2 half_width wide. At most bisection's steps plus SLACK_STEPS, and
    superlinear where the function is smooth. ``function(x, idx)`` gives the values at
    x[k] of the roots idx[k] (the roots still open, in one call)."""
    a, b = np.array(low, dtype=float), np.array(high, dtype=float)
    ya, yb = np.array(f_low, dtype=float), np.array(f_high, dtype=float)
    eps = np.asarray(half_width, dtype=float)
    flip = ya > 0.0  # orient every bracket as f(a) <= 0 <= f(b)
    a[flip], b[flip], ya[flip], yb[flip] = b[flip], a[flip], yb[flip], ya[flip]
    width0 = np.abs(b - a)
    kappa_1 = 0.2 / np.maximum(width0, np.finfo(float).tiny)
    n_max = np.ceil(np.log2(np.maximum(width0 / (2.0 * eps), 1.0))) + SLACK_STEPS
    done = (ya == 0.0) | (yb == 0.0)
    a[yb == 0.0] = b[yb == 0.0]
    b[ya == 0.0] = a[ya == 0.0]
    step = 0
    while True:
        # n_max caps it where a value is nan (neither side of the bracket takes it)
        open_ = np.flatnonzero(~done & (np.abs(b - a) > 2.0 * eps) & (step < n_max))
        if not len(open_):
            break
        x = _itp_point(a[open_], b[open_], ya[open_], yb[open_], eps[open_], kappa_1[open_], n_max[open_] - step)
        y = np.asarray(function(x, open_), dtype=float)
        lower, upper, hit = y < 0.0, y > 0.0, y == 0.0
        a[open_[lower]], ya[open_[lower]] = x[lower], y[lower]
        b[open_[upper]], yb[open_[upper]] = x[upper], y[upper]
        a[open_[hit]] = b[open_[hit]] = x[hit]
        done[open_[hit]] = True
        step += 1
    return np.asarray(0.5 * (a + b), dtype=float)


def _itp_point(
    a: FloatArray,
    b: FloatArray,
    ya: FloatArray,
    yb: FloatArray,
    eps: FloatArray,
    kappa_1: FloatArray,
    n_left: FloatArray,
) -> FloatArray:
    """ITP's next point: regula falsi, truncated towards the midpoint, projected into the
    ball around it that keeps bisection's worst case; and at least eps inside the bracket,
    so that once a point lies within eps of the root the next one, eps away on the
    other side, closes the bracket (regula falsi alone keeps landing on the same end)."""
    middle = 0.5 * (a + b)
    radius = np.maximum(eps * np.exp2(n_left) - 0.5 * np.abs(b - a), 0.0)
    falsi = (yb * a - ya * b) / (yb - ya)
    delta = kappa_1 * np.abs(b - a) ** KAPPA_2
    sigma = np.sign(middle - falsi)
    truncated = np.where(delta <= np.abs(middle - falsi), falsi + sigma * delta, middle)
    x = np.where(np.abs(truncated - middle) <= radius, truncated, middle - sigma * radius)
    return np.asarray(np.clip(x, np.minimum(a, b) + eps, np.maximum(a, b) - eps), dtype=float)


Steps = Callable[[FloatArray, IntArray], tuple[FloatArray, FloatArray]]  # (residual, model step) at x[j] of idx[j]


def polished(
    step: Steps,
    start: FloatArray,
    low: FloatArray,
    high: FloatArray,
    half_width: FloatArray,
    max_steps: int,
    order: float | None = None,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """For each j, a root of a residual in [low[j], high[j]] (negative below the root,
    positive above) by a model's steps from ``start[j]``, all in lockstep: ``step(x, idx)``
    gives the residual at x[k] of the roots idx[k] and the step its model takes from there
    (a Newton step). A step that leaves the bracket the values keep is a bisection. Done
    where the root is x plus the step d to within half_width[j]: where |d| is at most
    half_width, or, given the steps' ``order`` (Newton's 2: the error after a step C d^2,
    C from the last two; 1, a linear rate, bounds every superlinear one), where the steps
    shrink at it (d at most ``FAST`` of the step before, |d| (|d| / d_before)^order within
    half_width). Returns (root, which
    settled within ``max_steps`` evaluations: the others are nan, for a method with a
    guarantee, as are those whose bracket closes on one of its ends, the root beyond it)."""
    a, b = np.array(low, dtype=float), np.array(high, dtype=float)
    x = np.asarray(start, dtype=float)
    x = np.where(np.isfinite(x), np.clip(x, a, b), 0.5 * (a + b))  # no start: the middle
    before = np.full(len(x), np.nan)  # the step that gave x, where a model's
    root = np.full(len(x), np.nan)
    open_ = np.arange(len(x))
    for _ in range(max_steps):
        if not len(open_):
            break
        at = x[open_]
        r, d = (np.asarray(v, dtype=float) for v in step(at, open_))
        a[open_[r < 0.0]] = at[r < 0.0]
        b[open_[r > 0.0]] = at[r > 0.0]
        ahead = at + d
        inside = np.isfinite(ahead) & (ahead >= a[open_]) & (ahead <= b[open_])
        shrink = np.abs(d) / before[open_]  # nan after a bisection: no rate to go by
        predicted = np.inf if order is None else np.where(shrink <= FAST, np.abs(d) * shrink**order, np.inf)
        done = (r == 0.0) | (inside & (np.minimum(np.abs(d), predicted) <= half_width[open_]))
        root[open_[done]] = np.where(r[done] == 0.0, at[done], ahead[done])
        before[open_] = np.where(inside, np.abs(d), np.nan)
        x[open_] = np.where(inside, ahead, 0.5 * (a[open_] + b[open_]))
        closed = ~done & (a[open_] >= b[open_])  # a residual of one sign across the bracket
        open_ = open_[~done & ~closed]
    return root, np.isfinite(root)


FAST = 0.1  # a step at most this of the one before: the steps converge, at their order
