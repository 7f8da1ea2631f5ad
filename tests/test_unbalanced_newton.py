"""The phase-coordinate Newton against closed forms and its own Jacobian's finite differences."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.errors import ConvergenceError
from mgflow.kinds import current_load, power_load
from mgflow.kinds.base import LoadKind
from mgflow.unbalanced import newton
from mgflow.unbalanced.newton import GROUND, LoadGroup, PhaseEquations

E_V = 230.0


def _thevenin(z_ohm: complex, group: LoadGroup) -> PhaseEquations:
    """One node behind a source E (V) and its impedance z_ohm, one load to ground."""
    y = sp.csr_array(np.array([[1.0 / z_ohm]]))
    return PhaseEquations(y, np.array([E_V / z_ohm]), np.array([E_V]), 1e4, (group,))


def _group(kind: LoadKind, p_w: float, q_var: float, *parameters: float) -> LoadGroup:
    return LoadGroup(
        kind,
        np.array([0]),
        np.array([GROUND]),
        np.array([E_V]),
        np.array([p_w]),
        np.array([q_var]),
        tuple(np.array([x]) for x in parameters),
    )


def _constant_power(p_w: float, q_var: float) -> LoadGroup:
    return _group(power_load.KIND, p_w, q_var, 0.0, 0.0, 0.0, 0.0)


def test_constant_power_load_behind_an_impedance_solves_the_quadratic() -> None:
    """|V|^4 + (2(RP + XQ) - E^2)|V|^2 + |Z|^2 |S|^2 = 0, the larger root."""
    z, p, q = 0.08 + 0.05j, 6000.0, 2500.0
    eq = _thevenin(z, _constant_power(p, q))
    sol = newton.solve(eq, np.array([E_V + 0j]), 1e-12, 20)
    b = 2 * (z.real * p + z.imag * q) - E_V**2
    v2 = (-b + np.sqrt(b * b - 4 * abs(z) ** 2 * (p * p + q * q))) / 2
    assert abs(sol.v[0]) == pytest.approx(np.sqrt(v2), rel=1e-12)
    assert sol.iterations <= 6


def test_constant_current_load_is_linear_in_its_current_magnitude() -> None:
    """A current load draws |I| = |S| / E at the power factor angle: V = E - Z I exactly when
    I is taken at V's own angle, i.e. |V| solves |E|^2 = |V + Z I|^2 with |I| fixed."""
    z, p, q = 0.3 + 0.2j, 9000.0, 3000.0
    sol = newton.solve(_thevenin(z, _group(current_load.KIND, p, q)), np.array([E_V + 0j]), 1e-12, 20)
    v = sol.v[0]
    current = np.conj((p + 1j * q) / E_V) * v / abs(v)  # |I| fixed, at the load's angle to V
    assert abs(v + z * current) == pytest.approx(E_V, rel=1e-12)


@settings(max_examples=40)
@given(
    st.floats(0.1, 3.0),
    st.floats(0.1, 3.0),
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
    st.floats(0.5, 1.5),
    st.floats(-np.pi, np.pi),
)
def test_jacobian_matches_finite_differences_of_the_residual(
    alpha: float, beta: float, p_kw: float, q_kvar: float, v_pu: float, angle_rad: float
) -> None:
    """Two loads, wye to ground and delta between the two nodes, exponential laws."""
    kind = power_load.KIND
    group = LoadGroup(
        kind,
        np.array([0, 0]),
        np.array([GROUND, 1]),
        np.array([E_V, E_V * np.sqrt(3)]),
        np.array([p_kw, -q_kvar]) * 1e3,
        np.array([q_kvar, p_kw]) * 1e3,
        (np.array([alpha, beta]), np.array([beta, alpha]), np.zeros(2), np.zeros(2)),
    )
    y = sp.csr_array(np.array([[2.0 - 1.0j, -1.0 + 0.5j], [-1.0 + 0.5j, 1.5 - 1.0j]]))
    eq = PhaseEquations(y, np.zeros(2, dtype=complex), np.full(2, E_V), 1e4, (group,))
    v = E_V * v_pu * np.exp(1j * (angle_rad + np.array([0.0, -2.1])))
    jac = newton.jacobian(eq, v).toarray()
    h = 1e-6 * E_V
    for k in range(4):
        dx = np.zeros(4)
        dx[k] = h
        up = newton.residual(eq, v + dx[:2] + 1j * dx[2:])
        down = newton.residual(eq, v - dx[:2] - 1j * dx[2:])
        column = np.concatenate([(up - down).real, (up - down).imag]) / (2 * h)
        np.testing.assert_allclose(jac[:, k], column, rtol=1e-6, atol=1e-9 * np.max(np.abs(jac)))


def test_beyond_the_loadability_limit_it_says_so() -> None:
    z = 0.5 + 0.5j
    p_nose = E_V**2 / (2 * (abs(z) + z.real))  # the largest unity-power-factor power it can carry
    with pytest.raises(ConvergenceError) as raised:
        newton.solve(_thevenin(z, _constant_power(1.2 * p_nose, 0.0)), np.array([E_V + 0j]), 1e-10, 30)
    assert raised.value.iterations == 30
    assert len(raised.value.mismatch_history) == 31
