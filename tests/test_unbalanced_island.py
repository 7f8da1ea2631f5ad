"""Islands in phase coordinates (issue 24): a balanced island equals the positive-sequence
power flow, the units' currents and the Newton's Jacobian equal their central differences,
and a two-unit island with one phase-to-phase load equals its symmetrical-component solution
written here."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp
from feeders import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.errors import CaseError
from mgflow.kinds import UNIT_KINDS, power_load
from mgflow.network import compile_network
from mgflow.phase import Transformer, Vsource
from mgflow.unbalanced import island, newton, units
from mgflow.unbalanced.balanced import ROTATION, island_equations
from mgflow.unbalanced.build import build_network
from mgflow.unbalanced.circuit import GridFormingUnit, PhaseCircuit, Terminal
from mgflow.unbalanced.feeder import read_circuit
from mgflow.unbalanced.island import HeldSources, IslandEquations, UnitTable, circuit_island, solve_island
from mgflow.unbalanced.newton import LoadGroup, PhaseEquations
from mgflow.unbalanced.units import W1, W2, unit_currents

A = np.exp(2j * np.pi / 3)


def _flat(isl: IslandEquations) -> np.ndarray:
    angle0 = isl.secondary.angle0_rad if isl.secondary is not None else 0.0
    return np.tile(ROTATION, isl.eq.v_base_v.size // 3) * isl.eq.v_base_v * np.exp(1j * angle0)


@pytest.mark.parametrize("name", ["droop_12bus.yaml", "hierarchical_12bus.yaml", "lab_3dg.yaml", "pss_9dg.yaml"])
def test_a_balanced_island_through_phase_coordinates_is_its_positive_sequence(name: str) -> None:
    case = mgflow.load_case(f"cases/{name}")
    balanced = mgflow.solve(case, tol=1e-12)
    isl, nodes = island_equations(compile_network(case))
    sol = solve_island(isl, _flat(isl), 1e-12, 20)
    for bus in balanced.buses:
        v_pu = bus["v_pu"] * np.exp(1j * np.deg2rad(bus["angle_deg"]))
        k = nodes.index[f"{bus['id']}.1"]
        np.testing.assert_allclose(sol.v[k : k + 3] / isl.eq.v_base_v[k : k + 3], v_pu * ROTATION, rtol=0, atol=1e-10)
    assert sol.nu * case.base["f_hz"] == pytest.approx(balanced.frequency_hz, rel=1e-12)


@settings(max_examples=40)
@given(st.integers(0, 2**31 - 1))
def test_the_units_currents_derivatives_are_their_central_differences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m, v_base = 3, 230.0
    v = v_base * ROTATION[None, :] * (1 + 0.1 * (rng.normal(size=(m, 3)) + 1j * rng.normal(size=(m, 3))))
    y2, y0 = rng.normal(size=m) - 1j * rng.uniform(0, 1, m), rng.normal(size=m) * 0.1 + 0j
    g = rng.uniform(5, 50, m)

    def currents(v: np.ndarray) -> island.UnitCurrents:
        v1 = np.abs(v @ W1)
        return unit_currents(v, 1e3 * rng_p + 1j * (500 - g * (v1 - v_base)), -1j * g, y2, y0)

    rng_p = rng.uniform(-2, 2, m)
    at = currents(v)
    h = 1e-5 * v_base
    for k in range(3):
        e = np.zeros((m, 3), dtype=complex)
        e[:, k] = h
        d_re = (currents(v + e).current_a - currents(v - e).current_a) / (2 * h)
        d_im = (currents(v + 1j * e).current_a - currents(v - 1j * e).current_a) / (2 * h)
        a, b = at.di_dv[:, :, k], at.di_dvc[:, :, k]
        np.testing.assert_allclose(d_re, a + b, rtol=0, atol=1e-7 * np.abs(a + b).max())
        np.testing.assert_allclose(d_im, 1j * (a - b), rtol=0, atol=1e-7 * np.abs(a - b).max())
    # their laws act on the total power
    s_law = 1e3 * rng_p + 1j * (500 - g * (np.abs(v @ W1) - v_base))
    np.testing.assert_allclose((v * np.conj(at.current_a)).sum(axis=1), s_law, rtol=1e-12, atol=1e-9)


def _state_vector(v: np.ndarray, lay: island._Layout, nu: float, u: np.ndarray, q: np.ndarray) -> np.ndarray:
    parts = [v[lay.free].real, v[lay.free].imag, [nu] if lay.has_nu else [], u, q]
    return np.concatenate([np.asarray(p, dtype=float) for p in parts])


def _full_residual(isl: IslandEquations, lay: island._Layout, x: np.ndarray, v_fixed: np.ndarray) -> np.ndarray:
    v = v_fixed.copy()
    v[lay.free] = x[: lay.n_free] + 1j * x[lay.n_free : 2 * lay.n_free]
    nu = float(x[lay.nu_col]) if lay.has_nu else 1.0
    u, q = x[lay.uv_col : lay.q_col], x[lay.q_col :]
    eq = island._at_frequency(isl, nu)
    laws = island._laws(isl, v, nu, u)
    f, extra = island._residual(isl, lay, eq, v, island._units_injected(isl, v, laws), island._held_injected(isl, v, q))
    return np.concatenate([f.real, f.imag, extra])


@pytest.mark.parametrize("name", ["droop_12bus.yaml", "hierarchical_12bus.yaml"])
def test_the_island_jacobian_is_the_central_difference_of_its_equations(name: str) -> None:
    """Away from the solution, unbalanced (a random state): every block, the frequency's,
    the restoration angle's, u_v's and the held sources' Q columns included."""
    case = mgflow.load_case(f"cases/{name}")
    isl, _ = island_equations(compile_network(case), y2_s=np.full(len(case.dgs), 0.05 - 0.2j))
    lay = island._Layout(isl)
    rng = np.random.default_rng(7)
    v = _flat(isl) * (1 + 0.05 * (rng.normal(size=isl.eq.v_base_v.size) + 1j * rng.normal(size=isl.eq.v_base_v.size)))
    nu = 0.998 if lay.has_nu else 1.0  # the secondary control holds nu = 1
    u, q = rng.normal(size=lay.n_uv) * 0.01, rng.normal(size=len(isl.held.ids)) * 1e3
    x = _state_vector(v, lay, nu, u, q)
    eq, dy = island._at_frequency(isl, nu), isl.frequency.slope(nu)
    laws = island._laws(isl, v, nu, u)
    uc, hc = island._units_injected(isl, v, laws), island._held_injected(isl, v, q)
    jac = (
        island._jacobian(isl, lay, eq, dy, v, laws, uc, hc, newton.jacobian_pattern(isl.eq)).matrix(lay.size).toarray()
    )
    numeric = np.zeros_like(jac)
    for col in range(lay.size):
        h = 1e-6 * max(1.0, abs(x[col]))
        up, down = x.copy(), x.copy()
        up[col] += h
        down[col] -= h
        numeric[:, col] = (_full_residual(isl, lay, up, v) - _full_residual(isl, lay, down, v)) / (2 * h)
    scale = np.abs(jac).max(axis=1, keepdims=True)
    assert np.max(np.abs(jac - numeric) / scale) < 1e-6


def _two_unit_island(y2_s: np.ndarray, load_kva: complex) -> IslandEquations:
    """Two droop units on one bus (nodes 0, 1, 2), a constant-impedance load from a to b."""
    v_base, s_base = 230.0, 100e3
    v_ll = v_base * np.sqrt(3)
    load = LoadGroup(power_load.KIND, np.array([0]), np.array([1]), np.array([v_ll]), np.array([load_kva.real * 1e3]),
                     np.array([load_kva.imag * 1e3]), tuple(np.array([x]) for x in (2.0, 2.0, 0.0, 0.0)))  # fmt: skip
    zero = sp.csr_array((3, 3), dtype=complex)
    eq = PhaseEquations(zero, np.zeros(3, dtype=complex), np.full(3, v_base), s_base / 3, (load,))
    droop = UNIT_KINDS["droop"]
    units = UnitTable(("G1", "G2"), np.array([[0, 1, 2], [0, 1, 2]]), np.full(2, v_base), (droop, droop),
                      np.array([0.1, 0.05]), np.array([0.0, 0.02]), np.array([1.02, 1.01]), np.array([40.0, 25.0]),
                      np.array([8.0, 12.0]), np.array([-1, -1]), y2_s, np.full(2, 0.3 + 0j), s_base)  # fmt: skip
    held = HeldSources((), np.zeros((0, 3), dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros(0))
    unchanging = SimpleNamespace(admittance=lambda nu: zero, slope=lambda nu: zero)  # no branch: Y = 0 at every nu
    return IslandEquations(eq, unchanging, units, None, held, False)


def test_two_units_and_a_phase_to_phase_load_are_their_symmetrical_component_solution() -> None:
    """Sequence networks: the load J = Y (Va - Vb) draws I1 = J (1 - a) / 3, I2 = J (1 - a^2) / 3;
    the units take I2 = -y2 V2, so V2 = c V1; their total power is the load's, P = sum of
    p_law(nu) gives nu, Q = sum of q_law(|V1|) against Im S_L = -b |V1|^2 a quadratic in |V1|."""
    y2 = np.array([0.4 - 1.5j, 0.2 - 0.9j])
    load_kva = 30 + 12j
    isl = _two_unit_island(y2, load_kva)
    sol = solve_island(isl, _flat(isl), 1e-13, 20)
    units, v_base, s_base = isl.units, 230.0, 100e3
    y_load = np.conj(load_kva * 1e3) / (3 * v_base**2)  # at |Va - Vb| = sqrt(3) v_base
    c = -y_load * (1 - A * A) ** 2 / (3 * y2.sum() + y_load * (1 - A) * (1 - A * A))
    # Va - Vb per unit V1 (V1 real, the first unit's angle 0)
    drop = (1 - A * A) + c * (1 - A)
    s_per_v1sq = abs(drop) ** 2 * np.conj(y_load)  # S_L / |V1|^2
    g_f, g_q = units.gain, units.g_q
    # Q: sum(q_set + g_q (v_set - x)) s_base = Im(s) v_base^2 x^2, x = |V1| / v_base
    qa = s_per_v1sq.imag * v_base**2
    qb = g_q.sum() * s_base
    qc = -(units.q_set_pu.sum() + (g_q * units.v_set_pu).sum()) * s_base
    x = (-qb + np.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    v1 = x * v_base
    p_load = s_per_v1sq.real * v1**2
    nu = 1.0 - (p_load / s_base - units.p_set_pu.sum()) / g_f.sum()
    v_abc = v1 * np.array([1, A * A, A]) + c * v1 * np.array([1, A, A * A])
    assert sol.nu == pytest.approx(nu, rel=1e-12)
    np.testing.assert_allclose(sol.v, v_abc, rtol=0, atol=1e-10 * v_base)
    # each unit its own laws and its own negative-sequence admittance
    v2 = c * v1
    i2 = sol.unit_currents_a @ W2
    np.testing.assert_allclose(i2, -y2 * v2, rtol=1e-10)
    p_each = (sol.v[None, :] * np.conj(sol.unit_currents_a)).sum(axis=1).real / s_base
    np.testing.assert_allclose(p_each, units.p_set_pu + g_f * (1 - nu), rtol=0, atol=1e-12)


def _lv_island(y0_s: complex = 0.5 - 2.0j) -> tuple[PhaseCircuit, np.ndarray]:
    """The European LV test feeder with its source and transformer taken out and three
    four-leg grid-forming units (30 kVA-class droop gains, ``y0_s`` to the zero sequence) at
    its head, its middle and its end."""
    circuit, _ = read_circuit(CASES / "LVTestCase/Master.dss")
    kept = tuple(b for b in circuit.branches if not isinstance(b.model, (Vsource, Transformer)))
    buses = ("1", kept[400].terminals[1].bus, kept[-1].terminals[1].bus)
    y2 = np.array([1 / (0.05 + 0.3j), 1 / (0.08 + 0.4j), 1 / (0.06 + 0.35j)])
    units = tuple(
        GridFormingUnit(
            f"DG{k}",
            Terminal(bus, (1, 2, 3)),
            UNIT_KINDS["droop"],
            416.0,
            kp_rad_s_w=2 * np.pi * 0.5 / (30e3 * (1 + k)),
            kq_v_var=0.05 * 416 / 30e3,
            p_set_w=5e3 * k,
            q_set_var=1e3,
            v_set_pu=1.0 + 0.01 * k,
            y2_s=y2[k],
            y0_s=y0_s,
        )
        for k, bus in enumerate(buses)
    )
    return replace(circuit, branches=kept, units=units, regulators=()), y2


def test_an_unbalanced_islands_units_follow_their_laws() -> None:
    """The LV feeder's single-phase loads unbalance the island: each unit's total P is its droop
    law of the island's frequency, its positive-sequence |V| its Q law, its negative-sequence
    current its admittance's response to its negative-sequence voltage, to 1e-10; the units
    deliver what the loads draw and the lines lose."""
    circuit, y2 = _lv_island()
    network = build_network(circuit)
    isl = circuit_island(network)
    sol = solve_island(isl, network.v_start, 1e-10, 30)
    units = isl.units
    v_units = sol.v[units.nodes]
    s_units = (v_units * np.conj(sol.unit_currents_a)).sum(axis=1)
    w_nom = 2 * np.pi * network.f_hz
    kp = np.array([u.kp_rad_s_w for u in circuit.units])
    p_law = np.array([u.p_set_w for u in circuit.units]) + w_nom * (1 - sol.nu) / kp
    np.testing.assert_allclose(s_units.real, p_law, rtol=1e-10)
    v1_ll = np.abs(v_units @ W1) * np.sqrt(3)
    kq = np.array([u.kq_v_var for u in circuit.units])
    v_law = np.array([u.v_set_pu * u.v_base_v for u in circuit.units]) - kq * (s_units.imag - 1e3)
    np.testing.assert_allclose(v1_ll, v_law, rtol=1e-10)
    v2 = v_units @ W2
    assert np.abs(v2).min() > 1e-3 * np.abs(v_units @ W1).min()  # unbalanced indeed
    np.testing.assert_allclose(sol.unit_currents_a @ W2, -y2 * v2, rtol=1e-10)
    y = isl.frequency.admittance(sol.nu)
    lost = complex(np.sum(sol.v * np.conj(y @ sol.v)))
    drawn = sum(
        complex(np.sum(drop * np.conj(newton.load_currents(sol.v, replace(g, nu=sol.nu))[0])))
        for g in isl.eq.loads
        for drop in [newton.voltage_drop(sol.v, g)]
    )
    assert abs(s_units.sum() - lost - drawn) < 1e-8 * abs(s_units.sum())


def test_an_island_of_three_leg_units_floats_its_neutral_and_says_so() -> None:
    """Three-leg units (no zero-sequence path): the feeder's loads to earth return their currents
    through one another; the island solves, its neutral shifted, with a note."""
    circuit, _ = _lv_island(y0_s=0j)
    network = build_network(circuit)
    isl = circuit_island(network)
    assert any("neutral floats" in note for note in isl.notes)
    sol = solve_island(isl, network.v_start, 1e-10, 30)
    v0 = np.abs(sol.v[isl.units.nodes] @ units.W0)
    assert v0.max() > 1.0  # volts: the floating neutral's shift at the units


def test_a_single_load_to_earth_with_no_return_is_refused() -> None:
    """One single-phase load to earth is the island's only earth connection: refused."""
    circuit, _ = _lv_island(y0_s=0j)
    with pytest.raises(CaseError, match="no return path"):
        circuit_island(build_network(replace(circuit, injections=circuit.injections[:1])))
