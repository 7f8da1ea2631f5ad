"""The step that carries k directions as vector lanes (``periodic/lanes.py``): the same to
the bit as CasADi's own C of the k-direction step, which differentiates each direction
scalar by scalar, on a model with every kind of operation the period maps have."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mgflow.periodic import compiled, lanes, steps
from mgflow.periodic.period_map import Ode

K = 8


def _ode() -> Ode:
    """A small ODE with the operations of a stationary-frame model (products, quotients,
    sin/cos of an angle, squares and roots of magnitudes, a clip) and a bridge input."""
    t, x, p, u = ca.SX.sym("t"), ca.SX.sym("x", 4), ca.SX.sym("p", 2), ca.SX.sym("u", 1)
    magnitude = ca.sqrt(x[0] ** 2 + x[1] ** 2 + 1.0)
    f = ca.vertcat(
        -p[0] * x[0] + ca.cos(x[3]) * u[0] - x[1] / magnitude,
        p[1] * x[0] - ca.sin(x[3]) * x[2] + 0.5 * t,
        ca.fmin(ca.fmax(x[0] * x[1], -1.0), 1.0) - x[2] / (2.0 + x[2] ** 2),
        2.0 * x[1] - ca.if_else(x[0] < x[1], x[2], -x[2]),
    )
    zero = ca.Function("zero", [t, x, p], [ca.SX(0, 1)])
    return Ode(ca.Function("f", [t, x, p, u], [f]), zero, zero, 4, 2, 1)


def _inputs(rng: np.random.Generator) -> list[np.ndarray | float]:
    xv = rng.standard_normal((4, K + 1))
    return [
        xv,
        float(rng.random()),
        rng.standard_normal((1, K)) * 1e-3,
        1e-3 * float(rng.random()),
        rng.standard_normal((1, K)) * 1e-4,
        rng.random(2),
        rng.standard_normal(1),
    ]


@pytest.fixture(scope="module")
def libraries(tmp_path_factory: pytest.TempPathFactory) -> tuple[ca.Function, ca.Function, ca.Function]:
    """The k-direction step compiled with its lanes and as CasADi writes it, and the
    step itself (evaluated by CasADi's virtual machine)."""
    directory = tmp_path_factory.mktemp("cache")
    rk4 = steps.rk4_step(_ode())
    many = steps.rk4_tangent(rk4, K)
    bodies = steps.rk4_tangent_lanes(rk4, K)
    assert list(bodies) == [many.name()]
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("MGFLOW_CACHE_DIR", str(directory))
        laned, laned_paths, _ = compiled.compile_functions([many], bodies=bodies)
        plain, plain_paths, _ = compiled.compile_functions([many])
    assert laned_paths != plain_paths  # the lanes are in the code the library's name hashes
    return laned[many.name()], plain[many.name()], many


def test_the_lanes_are_casadis_k_direction_step_to_the_bit(libraries) -> None:
    laned, plain, many = libraries
    rng = np.random.default_rng(7)
    for _ in range(50):
        args = _inputs(rng)
        ours, theirs = np.asarray(laned(*args)), np.asarray(plain(*args))
        assert np.array_equal(ours, theirs)
        assert np.array_equal(ours, np.asarray(many(*args)))


def test_each_lane_is_the_one_direction_step_on_its_column(libraries) -> None:
    """Lane d against the one-direction step on direction d alone (the derivative of the
    step along it, a second function CasADi differentiates on its own)."""
    laned, _, _ = libraries
    one = steps.rk4_tangent(steps.rk4_step(_ode()), 1)
    args = _inputs(np.random.default_rng(8))
    ours = np.asarray(laned(*args))
    for d in range(K):
        column = [args[0][:, [0, d + 1]], args[1], args[2][:, d], args[3], args[4][:, d], args[5], args[6]]
        assert np.array_equal(np.asarray(one(*column))[:, 1], ours[:, d + 1])


def test_a_direction_through_an_operation_outside_the_tables_keeps_casadis_code() -> None:
    """sin on a direction is not a derivative's operation: the body is refused, not guessed."""
    xv = ca.SX.sym("XV", 1, 2)
    one = ca.Function("one", [xv], [ca.horzcat(xv[0], ca.sin(xv[1]))])
    many = ca.Function("many", [ca.SX.sym("XV", 1, K + 1)], [ca.SX.zeros(1, K + 1)])
    with pytest.raises(lanes.NotLanedError):
        lanes.lane_body(one, many, lanes.Seeds((1,), (1,)))
