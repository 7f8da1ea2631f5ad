"""The line models as a table: each model (``lines[].model``) is its equivalent π at the
angular speed w, that π's d/dw, and the studies that take it.

Every law is real arithmetic on (real, imaginary) pairs, like ``mgflow.elements``, so one
function evaluates numpy arrays (the Newton power flow at one nu, the scan at a column of
frequencies) and CasADi symbols (the EOPF, where nu is a decision). A model's π is given as
its nodes see it: the series admittance between them and the shunt at each end, the from
end's behind the ideal transformer t (divided by |t|^2); ``elements.pi_two_port`` makes the
two-port, and since that map is linear in the admittances at a fixed t, the two-port's d/dw
is the same map of the π's d/dw: one written derivative per model, checked against central
differences and against CasADi's AD in tests/test_line_models.py.

``Branches.model`` holds each branch's code (the feeders are ``pi``). A study asks
``refuse_unsupported`` whether the table lets it take every branch; the time-domain models
(the averaged model of ``simulate``/``modes`` and its phasor start, the stationary-frame
model of ``pss``) carry a line as a lumped circuit, a series RL state with capacitors at its
nodes, so they take the lumped models only.

A model whose resistance and inductance depend on frequency (earth-return terms of the
phase matrices, to come) is one more row: its ``pi`` evaluates r(w), x(w) before the law and
its ``pi_dw`` adds dr/dw and dx/dw by the chain rule; the callers see the same π. Its
parameters beyond (r, x, b) come as further columns of the branch table, passed through
``LineData`` (a new field with its default for the models that do not read it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final, NamedTuple

import numpy as np

from mgflow import elements
from mgflow.elements import BranchParts, Pair

# The studies a line model can be in, as a CaseError names them.
POWER_FLOW: Final = "the power flow"
EOPF: Final = "the EOPF"
TIME_DOMAIN: Final = "the time-domain model"  # simulate, modes, the EOPF's stability check
PSS: Final = "the stationary-frame model (pss)"
SCAN: Final = "the scan"
ALL_STUDIES: Final = frozenset((POWER_FLOW, EOPF, TIME_DOMAIN, PSS, SCAN))


class LineData(NamedTuple):
    """What a model's law reads of its branches (arrays, or columns for the scan and the
    EOPF): r and x at f*, the total charging b at f*, the from end's t = tap_re + j tap_im."""

    r_pu: Any
    x_pu: Any
    b_pu: Any
    tap_re: Any
    tap_im: Any


class PiSection(NamedTuple):
    """A branch's equivalent π as its nodes see it (each a (real, imaginary) pair)."""

    series: Pair
    from_end: Pair  # behind the transformer: the shunt at the from end over |t|^2
    to_end: Pair


@dataclass(frozen=True)
class LineModel:
    name: str  # its lines[].model
    code: int  # its Branches.model
    pi: Callable[[LineData, Any], PiSection]  # the equivalent π at w
    pi_dw: Callable[[LineData, Any], PiSection]  # its d/dw
    studies: frozenset[str]  # the studies that take it

    def two_port(self, line: LineData, w: Any) -> BranchParts:
        return _two_port(self.pi(line, w), line)

    def two_port_dw(self, line: LineData, w: Any) -> BranchParts:
        return _two_port(self.pi_dw(line, w), line)


def _two_port(pi: PiSection, line: LineData) -> BranchParts:
    return elements.pi_two_port(*pi.series, pi.from_end, pi.to_end, line.tap_re, line.tap_im)


def _lumped_pi(line: LineData, w: Any) -> PiSection:
    """MATPOWER's branch: the series r + j w x with half the charging at each end."""
    b_from, b_to = elements.charging_at_ends(line.b_pu, line.tap_re, line.tap_im)
    return PiSection(
        elements.series_admittance(line.r_pu, line.x_pu, w),
        elements.capacitor_admittance(b_from, w),
        elements.capacitor_admittance(b_to, w),
    )


def _lumped_pi_dw(line: LineData, w: Any) -> PiSection:
    b_from, b_to = elements.charging_at_ends(line.b_pu, line.tap_re, line.tap_im)
    return PiSection(
        elements.series_admittance_derivative(line.r_pu, line.x_pu, w),
        elements.capacitor_admittance_derivative(b_from),
        elements.capacitor_admittance_derivative(b_to),
    )


class UniformLine(NamedTuple):
    """A uniform line's exact equivalent π at w, Z' and Y'/2, and their d/dw (pairs)."""

    z_series: Pair
    y_half: Pair
    dz_series: Pair
    dy_half: Pair


# Below this |theta^2| the hyperbolic ratios are their Taylor series (to theta^6), which
# the closed forms lose to cancellation; the series' first omitted term is below 1e-17.
SERIES_THETA2: Final = 1e-3


def uniform_line(r_pu: Any, x_pu: Any, b_pu: Any, w_pu: Any) -> UniformLine:
    """The telegrapher's equations solved exactly for a line of total series r + j w x and
    total shunt j w b (x and b at omega*, spread uniformly along it): with theta^2 = u = z y,
    Z' = z S(u), S = sinh(theta) / theta, and Y'/2 = (y / 2) T(u), T = tanh(theta/2) / (theta/2),
    both even in theta; at theta -> 0 the lumped π. dS/du = (cosh theta - S) / (2 u) and
    dT/du = (1 - tanh^2(theta/2) - T) / (2 u)."""
    z: Pair = (r_pu, w_pu * x_pu)
    y: Pair = (0.0 * b_pu, w_pu * b_pu)
    u = elements.pair_product(z, y)
    du: Pair = (-2.0 * w_pu * x_pu * b_pu, r_pu * b_pu)  # d(z y)/dw = j (x y + z b)
    small = u[0] * u[0] + u[1] * u[1] < SERIES_THETA2 * SERIES_THETA2
    # Re u = -w^2 x b <= 0 (x, b > 0 by the schema); u = -1 where the series takes over.
    safe: Pair = (_select(small, -1.0, u[0]), _select(small, 0.0, u[1]))
    s_closed, ds_closed, t_closed, dt_closed = _hyperbolic_ratios(safe)
    s_ratio = _choose(small, _polynomial(u, (1.0, 1 / 6, 1 / 120, 1 / 5040)), s_closed)
    ds_ratio = _choose(small, _polynomial(u, (1 / 6, 1 / 60, 1 / 1680)), ds_closed)
    t_ratio = _choose(small, _polynomial(u, (1.0, -1 / 12, 1 / 120, -17 / 20160)), t_closed)
    dt_ratio = _choose(small, _polynomial(u, (-1 / 12, 1 / 60, -17 / 6720)), dt_closed)
    ds_dw, dt_dw = elements.pair_product(ds_ratio, du), elements.pair_product(dt_ratio, du)
    z_series = elements.pair_product(z, s_ratio)
    y_t = elements.pair_product(y, t_ratio)
    dz = elements.pair_product(z, ds_dw)
    dy = elements.pair_product(y, dt_dw)
    return UniformLine(
        z_series=z_series,
        y_half=(0.5 * y_t[0], 0.5 * y_t[1]),
        dz_series=(-x_pu * s_ratio[1] + dz[0], x_pu * s_ratio[0] + dz[1]),  # j x S + z dS/dw
        dy_half=(0.5 * (-b_pu * t_ratio[1] + dy[0]), 0.5 * (b_pu * t_ratio[0] + dy[1])),  # (j b T + y dT/dw) / 2
    )


def _hyperbolic_ratios(u: Pair) -> tuple[Pair, Pair, Pair, Pair]:
    """(S, dS/du, T, dT/du) of u = theta^2 (Re u < 0) by the closed forms, theta = p + j q
    with q = sqrt((|u| - Re u) / 2) > 0 and p = Im u / (2 q), free of cancellation."""
    modulus = (u[0] * u[0] + u[1] * u[1]) ** 0.5
    q = (0.5 * (modulus - u[0])) ** 0.5
    p = u[1] / (2.0 * q)
    theta: Pair = (p, q)
    sinh_p, cosh_p, cos_q, sin_q = _sinh(p), _cosh(p), _cos(q), _sin(q)
    s_ratio = elements.pair_quotient((sinh_p * cos_q, cosh_p * sin_q), theta)
    cosh_theta: Pair = (cosh_p * cos_q, sinh_p * sin_q)
    two_u: Pair = (2.0 * u[0], 2.0 * u[1])
    ds = elements.pair_quotient((cosh_theta[0] - s_ratio[0], cosh_theta[1] - s_ratio[1]), two_u)
    # tanh(theta/2) = (sinh p + j sin q) / (cosh p + cos q); the denominator written as
    # 2 (sinh^2(p/2) + cos^2(q/2)) keeps its accuracy near the half-wave pole (q -> pi).
    sinh_half, cos_half = _sinh(0.5 * p), _cos(0.5 * q)
    denominator = 2.0 * (sinh_half * sinh_half + cos_half * cos_half)
    tanh_half: Pair = (sinh_p / denominator, sin_q / denominator)
    t_ratio = elements.pair_quotient(tanh_half, (0.5 * p, 0.5 * q))
    tanh2 = elements.pair_product(tanh_half, tanh_half)
    dt = elements.pair_quotient((1.0 - tanh2[0] - t_ratio[0], -tanh2[1] - t_ratio[1]), two_u)
    return s_ratio, ds, t_ratio, dt


def _polynomial(u: Pair, coefficients: tuple[float, ...]) -> Pair:
    """sum_k c_k u^k by Horner's rule, u a pair."""
    re: Any = coefficients[-1]
    im: Any = 0.0 * u[0]
    for c in reversed(coefficients[:-1]):
        re, im = elements.pair_product((re, im), u)
        re = re + c
    return re, im


def _is_symbolic(value: Any) -> bool:
    """A CasADi expression (tested by its module, so the power flow never imports CasADi)."""
    return type(value).__module__.startswith("casadi")


def _select(condition: Any, a: Any, b: Any) -> Any:
    """a where condition, else b: numpy's where, or CasADi's if_else for a symbol."""
    if _is_symbolic(condition):
        import casadi as ca

        return ca.if_else(condition, a, b)
    return np.where(condition, a, b)


def _choose(condition: Any, a: Pair, b: Pair) -> Pair:
    return _select(condition, a[0], b[0]), _select(condition, a[1], b[1])


def _elementary(name: str) -> Callable[[Any], Any]:
    def apply(value: Any) -> Any:
        if _is_symbolic(value):
            import casadi as ca

            return getattr(ca, name)(value)
        return getattr(np, name)(value)

    return apply


_sinh, _cosh, _sin, _cos = (_elementary(name) for name in ("sinh", "cosh", "sin", "cos"))


def _distributed_pi(line: LineData, w: Any) -> PiSection:
    """The exact π of ``uniform_line``: 1 / Z' between the nodes, Y'/2 at each end."""
    exact = uniform_line(line.r_pu, line.x_pu, line.b_pu, w)
    tap2 = line.tap_re * line.tap_re + line.tap_im * line.tap_im
    y_half = exact.y_half
    return PiSection(elements.pair_quotient((1.0, 0.0), exact.z_series), (y_half[0] / tap2, y_half[1] / tap2), y_half)


def _distributed_pi_dw(line: LineData, w: Any) -> PiSection:
    exact = uniform_line(line.r_pu, line.x_pu, line.b_pu, w)
    tap2 = line.tap_re * line.tap_re + line.tap_im * line.tap_im
    y_s = elements.pair_quotient((1.0, 0.0), exact.z_series)
    dy_s = elements.pair_product(exact.dz_series, elements.pair_product(y_s, y_s))  # d(1/Z') = -dZ' / Z'^2
    dy_half = exact.dy_half
    return PiSection((-dy_s[0], -dy_s[1]), (dy_half[0] / tap2, dy_half[1] / tap2), dy_half)


SHORT, PI, DISTRIBUTED = 0, 1, 2  # Branches.model
MODELS: Final = {
    model.code: model
    for model in (
        # A short line is a π without charging (validation refuses a charging on it).
        LineModel("short", SHORT, _lumped_pi, _lumped_pi_dw, ALL_STUDIES),
        LineModel("pi", PI, _lumped_pi, _lumped_pi_dw, ALL_STUDIES),
        # Its exact π is a function of frequency, which no fixed RLC circuit of the
        # time-domain models is: they refuse it rather than approximate it silently.
        LineModel("distributed", DISTRIBUTED, _distributed_pi, _distributed_pi_dw, frozenset((POWER_FLOW, EOPF, SCAN))),
    )
}
CODES: Final = {model.name: code for code, model in MODELS.items()}


def model_code(given: str | None, b_pu: float) -> int:
    """A line's model: as given, else pi where it has a charging, else short."""
    if given is not None:
        return CODES[given]
    return PI if b_pu != 0.0 else SHORT


def groups(codes: Any) -> list[tuple[LineModel, Any]]:
    """(model, the indices of its branches) for each law present in ``codes``: models that
    share a law (short and pi) are one group, evaluated together."""
    codes = np.asarray(codes, dtype=np.int64)
    laws: dict[Any, tuple[LineModel, list[int]]] = {}
    for code in np.unique(codes).tolist():
        model = MODELS[code]
        laws.setdefault(model.pi, (model, []))[1].append(code)
    if not laws:  # no branches: the lumped law evaluates the empty arrays
        return [(MODELS[PI], codes)]
    return [(model, np.flatnonzero(np.isin(codes, members))) for model, members in laws.values()]


def unsupported(codes: Any, study: str) -> tuple[int, LineModel] | None:
    """The first branch (index, model) whose model ``study`` does not take, or None."""
    for k, code in enumerate(np.asarray(codes).tolist()):
        if study not in MODELS[code].studies:
            return k, MODELS[code]
    return None
