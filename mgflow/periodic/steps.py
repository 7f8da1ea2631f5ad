"""What both carrier windows of the period map are made of (``period_map``,
``interleaved``): the RK4 step and the steps that carry directions beside the state, the
PWM legs' rising instants and bridge voltages, and the sorting network that orders the
instants (fmin/fmax, so that they stay differentiable functions of the sampled state)."""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

import casadi as ca

from mgflow import devices
from mgflow.periodic import lanes

if TYPE_CHECKING:
    from mgflow.periodic.period_map import Ode

BLOCK = 8  # directions of the block tangent: cheaper a direction than one at a time, and the
# C code grows with it (16 made 3.4 MB of C and doubled the compile)


def rk4_step(ode: Ode) -> ca.Function:
    t, h = ca.SX.sym("t"), ca.SX.sym("h")
    x, p, u = ca.SX.sym("x", ode.n_x), ca.SX.sym("p", ode.n_p), ca.SX.sym("u", ode.n_u)
    k1 = ode.f(t, x, p, u)
    k2 = ode.f(t + h / 2, x + h / 2 * k1, p, u)
    k3 = ode.f(t + h / 2, x + h / 2 * k2, p, u)
    k4 = ode.f(t + h, x + h * k3, p, u)
    return ca.Function("rk4", [x, t, h, p, u], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


def rk4_tangent(rk4: ca.Function, k: int) -> ca.Function:
    """([x, V], t, dt, h, dh, p, u) -> [the step, its derivative along (V, dt, dh)]: k
    directions of the state, the step's start and its length."""
    n = rk4.size1_in(0)
    xv, t, h = ca.SX.sym("XV", n, k + 1), ca.SX.sym("t"), ca.SX.sym("h")
    p, u = ca.SX.sym("p", rk4.size1_in(3)), ca.SX.sym("u", rk4.size1_in(4))
    dt, dh = ca.SX.sym("dt", 1, k), ca.SX.sym("dh", 1, k)
    x, v = xv[:, 0], xv[:, 1:]
    y = rk4(x, t, h, p, u)
    dy = ca.jtimes(y, ca.vertcat(x, t, h), ca.vertcat(v, dt, dh))
    return ca.Function(f"rk4_tangent_{k}", [xv, t, dt, h, dh, p, u], [ca.horzcat(y, dy)])


# rk4_tangent's one-direction function: the direction is XV's second column, dt and dh;
# the step's is its output's second column
_TANGENT_SEEDS = lanes.Seeds(input_columns=(1, None, 0, None, 0, None, None), output_columns=(1,))


def rk4_tangent_lanes(rk4: ca.Function, k: int) -> dict[str, str]:
    """The C body of ``rk4_tangent(rk4, k)`` with its k directions as vector lanes, by the
    function's name (``lanes``); none where the step has an operation the lanes lack."""
    many = rk4_tangent(rk4, k)
    try:
        return {many.name(): lanes.lane_body(rk4_tangent(rk4, 1), many, _TANGENT_SEEDS)}
    except lanes.NotLanedError:
        return {}


class LaneBodies(Mapping[str, str]):
    """``rk4_tangent_lanes(rk4, k)``, written when first read: a compile reads it, CasADi's
    VM evaluates CasADi's own operations and never does (0.3 CPU-s a map on droop_3dg)."""

    def __init__(self, rk4: ca.Function, k: int) -> None:
        self._rk4, self._k = rk4, k
        self._bodies: dict[str, str] | None = None

    def _written(self) -> dict[str, str]:
        if self._bodies is None:
            self._bodies = rk4_tangent_lanes(self._rk4, self._k)
        return self._bodies

    def __getitem__(self, name: str) -> str:
        return self._written()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._written())

    def __len__(self) -> int:
        return len(self._written())


def step_tangent(kind: str, rk4: ca.Function, ode: Ode, k: int) -> ca.Function:
    """The step that carries k directions beside the state: "exact", the derivative of the
    RK4 step (the Jacobian of the discrete map, Aprille & Trick); "dee", the discrete
    exponential expansion (thesis eq. 2.26-2.27)."""
    if kind == "exact":
        return rk4_tangent(rk4, k)
    if kind == "dee":
        return _dee_tangent(rk4, ode, k)
    raise ValueError(f"no step tangent {kind!r}")


DEE_TERMS = 6  # Taylor terms of exp(F h): 2.2e-8 relative on pss_9dg's stiffest step (|F h|_1 = 3.2,
# its spectral radius 0.24), 8 terms 1.9e-11: either far below the midpoint rule's own
# error (DEE's Phi is 3.7e-6 from the map's on pss_3dg, 1.3e-5 on pss_9dg); each term a sparse product


def _dee_tangent(rk4: ca.Function, ode: Ode, k: int) -> ca.Function:
    """([x, V], t, dt, h, dh, p, u) -> [the RK4 step, exp(F_m h) (V - f(t, x) dt) +
    f(t + h, x_h) (dt + dh)]: F_m, the Jacobian of f at the step's midpoint (t + h/2,
    (x + x_h)/2) (eq. 2.27), frozen over the step; the f terms are how the flow moves with
    the step's start and end, which a switching instant that follows the sampled state
    moves (a saltation where the bridge voltage jumps, telescoping elsewhere). F is sparse
    (pss_9dg: 1007 of 44100 entries), and the series' terms are products with it."""
    n = rk4.size1_in(0)
    xv, t, h = ca.SX.sym("XV", n, k + 1), ca.SX.sym("t"), ca.SX.sym("h")
    p, u = ca.SX.sym("p", rk4.size1_in(3)), ca.SX.sym("u", rk4.size1_in(4))
    dt, dh = ca.SX.sym("dt", 1, k), ca.SX.sym("dh", 1, k)
    xs = ca.SX.sym("x", n)
    jacobian = ca.Function("f_x", [t, xs, p, u], [ca.jacobian(ode.f(t, xs, p, u), xs)])
    x, v = xv[:, 0], xv[:, 1:]
    y = rk4(x, t, h, p, u)
    f_h = jacobian(t + h / 2, (x + y) / 2, p, u) * h
    w = v - ca.mtimes(ode.f(t, x, p, u), dt)
    total = w
    for j in range(DEE_TERMS, 0, -1):  # Horner: w + F h (w + F h / 2 (w + ...))
        total = w + ca.mtimes(f_h, total) / j
    dy = total + ca.mtimes(ode.f(t + h, y, p, u), dt + dh)
    return ca.Function(f"dee_tangent_{k}", [xv, t, dt, h, dh, p, u], [ca.horzcat(y, dy)])


def rise_delays(reference: Any, half_dc: list[float], t_c: float) -> list[Any]:
    """Per leg of each switched unit (alpha, beta of its sampled reference in ``reference``),
    the time from the sample to its rising instant, (1 - m) T_c / 4 with m clipped to +-1;
    it falls as long before the next sample."""
    delays: list[Any] = []
    for k, scale in enumerate(half_dc):
        for m in devices.phase_modulation(reference[2 * k], reference[2 * k + 1], scale):
            delays.append((1.0 - ca.fmin(ca.fmax(m, -1.0), 1.0)) * (t_c / 4.0))
    return delays


def bridge_column(legs: list[Any], half_dc: list[float]) -> Any:
    """The bridge voltages (alpha, beta per switched unit) of legs at +-1, three a unit."""
    column: list[Any] = []
    for k, scale in enumerate(half_dc):
        leg_a, leg_b, leg_c = legs[3 * k : 3 * k + 3]
        column += list(devices.bridge_voltage_pu(leg_a, leg_b, leg_c, scale))
    return ca.vertcat(*column)


def merged(symbolic: list[Any], constants: list[float]) -> list[Any]:
    """Two sorted lists merged by Batcher's odd-even merge (fmin/fmax), both padded with
    +inf to one power of two and the padding dropped: O((n + m) log(n + m)) compare-
    exchanges, those between constants folded as CasADi builds them."""
    size = 1
    while size < max(len(symbolic), len(constants)):
        size *= 2
    pad = [ca.SX(math.inf)] * size
    values = (list(symbolic) + pad)[:size] + ([ca.SX(c) for c in constants] + pad)[:size]
    _odd_even_merge(values, 0, 2 * size, 1)
    return values[: len(symbolic) + len(constants)]


def sorted_network(values: list[Any]) -> list[Any]:
    """Batcher's odd-even merge sort with fmin/fmax, padded with +inf to a power of two."""
    size = 1
    while size < len(values):
        size *= 2
    s = list(values) + [ca.SX(math.inf)] * (size - len(values))
    width = 1
    while width < size:
        for low in range(0, size, 2 * width):
            _odd_even_merge(s, low, 2 * width, 1)
        width *= 2
    return s[: len(values)]


def _odd_even_merge(s: list[Any], low: int, n: int, r: int) -> None:
    """Merges in place the two sorted halves of s[low : low + n] taken at stride r."""
    step = 2 * r
    if step < n:
        _odd_even_merge(s, low, n, step)
        _odd_even_merge(s, low + r, n, step)
        for i in range(low + r, low + n - r, step):
            s[i], s[i + r] = ca.fmin(s[i], s[i + r]), ca.fmax(s[i], s[i + r])
    else:
        s[low], s[low + r] = ca.fmin(s[low], s[low + r]), ca.fmax(s[low], s[low + r])
