"""The switched period map on an open-loop SPWM bridge into an RL load, against its exact
periodic solution (exponentials between the switching instants, written here from the
PWM's definition) and against the Bessel-function sidebands of regular-sampled SPWM."""

from __future__ import annotations

import dataclasses
import itertools
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow import devices
from mgflow.converters import DEFAULT_STEPS_PER_CARRIER, Bridges
from mgflow.periodic.interleaved import fixed_sampling
from mgflow.periodic.period_map import Ode, build_period_functions
from mgflow.periodic.spectrum import constant_amplitudes, linear_amplitudes
from mgflow.periodic.steps import merged, sorted_network

F_HZ, M_F, M, HALF_DC, R, L = 50.0, 21, 0.8, 1.0, 0.5, 2e-3
W = 2 * math.pi * F_HZ
T = 1 / F_HZ
T_C = T / M_F
A = np.exp(2j * math.pi / 3)


def open_loop_bridge() -> tuple[Ode, Bridges]:
    """x = (theta, i_alpha, i_beta): theta turns at omega*, the reference M e^{j theta}."""
    t, x, p, u = ca.SX.sym("t"), ca.SX.sym("x", 3), ca.SX.sym("p", 1), ca.SX.sym("u", 2)
    f = ca.vertcat(W, (u[0] - R * x[1]) / L, (u[1] - R * x[2]) / L)
    reference = M * HALF_DC * ca.vertcat(ca.cos(x[0]), ca.sin(x[0]))
    ode = Ode(
        f=ca.Function("f", [t, x, p, u], [f]),
        reference=ca.Function("reference", [t, x, p], [reference]),
        outputs=ca.Function("outputs", [t, x, p], [x]),
        n_x=3,
        n_p=1,
        n_u=2,
    )
    bridges = Bridges((True,), (HALF_DC,), (2.0,), M_F, DEFAULT_STEPS_PER_CARRIER, T)
    return ode, bridges


def exact_pieces() -> list[tuple[float, float, complex]]:
    """(start, end, bridge voltage) of every piece of the period, from the definition: the
    leg k is up while the triangle (1 at the carrier's peaks, -1 between) is below its
    reference sampled at the peak, M cos(theta_k - 2 pi k / 3)."""
    pieces = []
    for k in range(M_F):
        start = k * T_C
        refs = [M * math.cos(W * start - 2 * math.pi * leg / 3) for leg in range(3)]
        up = [((1 - m) * T_C / 4, T_C - (1 - m) * T_C / 4) for m in refs]
        cuts = sorted({0.0, T_C, *(a for a, _ in up), *(b for _, b in up)})
        for a, b in itertools.pairwise(cuts):
            mid = 0.5 * (a + b)
            legs = [1.0 if on <= mid <= off else -1.0 for on, off in up]
            v = 2 / 3 * HALF_DC * sum(level * A**leg for leg, level in enumerate(legs))
            pieces.append((start + a, start + b, v))
    return pieces


def exact_shifted_pieces(phase: float) -> list[tuple[float, float, complex]]:
    """As ``exact_pieces`` with the carrier ``phase`` (of a carrier period) late: the leg
    samples at (k + phase) T_c and is up from a to T_c - a after it, into the next period."""
    pulses: list[list[tuple[float, float]]] = [[], [], []]
    for k in range(-1, M_F):
        sample = (k + phase) * T_C
        for leg in range(3):
            m = M * math.cos(W * sample - 2 * math.pi * leg / 3)
            pulses[leg].append((sample + (1 - m) * T_C / 4, sample + T_C - (1 - m) * T_C / 4))
    cuts = sorted({0.0, T, *(t for leg in pulses for pulse in leg for t in pulse if 0.0 < t < T)})
    pieces = []
    for a, b in itertools.pairwise(cuts):
        mid = 0.5 * (a + b)
        legs = [1.0 if any(on <= mid <= off for on, off in leg) else -1.0 for leg in pulses]
        pieces.append((a, b, 2 / 3 * HALF_DC * sum(level * A**leg for leg, level in enumerate(legs))))
    return pieces


def exact_periodic_current(pieces: list[tuple[float, float, complex]] | None = None) -> complex:
    """i0 of i(T) = i0: the affine maps of the pieces composed, i -> e^{-R d/L} i + (1 - e^{-R d/L}) v / R."""
    gain, offset = 1.0 + 0j, 0j
    for a, b, v in exact_pieces() if pieces is None else pieces:
        decay = math.exp(-R * (b - a) / L)
        gain, offset = decay * gain, decay * offset + (1 - decay) * v / R
    return offset / (1 - gain)


def test_the_switched_map_keeps_the_exact_periodic_solution_of_an_open_loop_bridge() -> None:
    ode, bridges = open_loop_bridge()
    functions = build_period_functions(bridges, ode, max_step_s=T_C)
    i0 = exact_periodic_current()
    x0 = np.array([0.0, i0.real, i0.imag])
    x_t = np.asarray(functions.period(x0, [0.0]), dtype=float).ravel()
    assert x_t[0] == pytest.approx(2 * math.pi, abs=1e-12)
    assert np.max(np.abs(x_t[1:] - x0[1:])) <= 1e-9 * abs(i0)
    # Phi of the currents is exp(-R T / L), whatever the switching.
    _, phi_v = functions.tangent(x0, [0.0], [0.0, 1.0, 0.0])
    assert float(phi_v[1]) == pytest.approx(math.exp(-R * T / L), rel=1e-8)


@pytest.mark.parametrize("phase", [0.3, 0.5, 0.85])
def test_a_carrier_with_a_phase_keeps_the_exact_periodic_solution(phase: float) -> None:
    """The interleaved map (the held sample a state) with the carrier ``phase`` late; its
    held sample at t = 0 is the reference at the last sampling instant, (phase - 1) T_c."""
    ode, bridges = open_loop_bridge()
    bridges = dataclasses.replace(bridges, carrier_offset=(phase,))
    functions = build_period_functions(bridges, ode, T_C, fixed_sampling(bridges))
    i0 = exact_periodic_current(exact_shifted_pieces(phase))
    held = M * HALF_DC * np.exp(1j * W * (phase - 1) * T_C)
    y0 = np.array([0.0, i0.real, i0.imag, held.real, held.imag])
    y_t = np.asarray(functions.period(y0, [0.0]), dtype=float).ravel()
    assert np.max(np.abs(y_t[1:3] - y0[1:3])) <= 1e-9 * abs(i0)
    assert np.max(np.abs(y_t[3:] - y0[3:])) <= 1e-12
    t_end, levels, _ = (np.asarray(out, dtype=float) for out in functions.record(y0, [0.0]))
    exact = exact_shifted_pieces(phase)
    orders = np.arange(1, 2 * M_F + 6)
    recorded = constant_amplitudes(np.concatenate([[0.0], t_end.ravel()]), levels[0], T, orders)
    definition = constant_amplitudes(
        np.array([exact[0][0]] + [b for _, b, _ in exact]), np.array([v.real for *_, v in exact]), T, orders
    )
    assert np.max(np.abs(recorded - definition)) < 1e-12


def test_a_segment_of_no_length_adds_nothing_to_the_harmonics() -> None:
    t = np.linspace(0.0, T, 41)
    y = np.cos(W * t) + 0.1 * np.sin(7 * W * t)
    doubled = np.insert(t, 17, t[17])
    y_doubled = np.insert(y, 17, y[17])
    orders = np.arange(1, 10)
    assert np.allclose(linear_amplitudes(doubled, y_doubled, T, orders), linear_amplitudes(t, y, T, orders), atol=1e-15)


def test_the_bridge_voltage_record_is_the_pwm_of_the_definition() -> None:
    ode, bridges = open_loop_bridge()
    functions = build_period_functions(bridges, ode, max_step_s=T_C)
    t_end, levels, _ = (np.asarray(out, dtype=float) for out in functions.record([0.0, 0.0, 0.0], [0.0]))
    edges = np.concatenate([[0.0], t_end.ravel()])
    orders = np.arange(1, 2 * M_F + 6)
    recorded = constant_amplitudes(edges, levels[0], T, orders)
    pieces = exact_pieces()
    exact = constant_amplitudes(
        np.array([pieces[0][0]] + [b for _, b, _ in pieces]), np.array([v.real for *_, v in pieces]), T, orders
    )
    assert np.max(np.abs(recorded - exact)) < 1e-12


def test_every_harmonic_of_the_bridge_is_the_bessel_closed_form_of_regular_sampled_spwm() -> None:
    """Symmetric regular sampling, the pulse of carrier period k centred half a carrier
    after its sample M cos(w t_k): summing each pulse's Fourier integral and expanding
    sin(eps (1 + M cos psi_k)) by Jacobi-Anger, the leg's harmonic h = m m_f + n has
    amplitude (4 / (q pi)) (v_dc / 2) J_n(q pi M / 2) |sin eps| (n even) or |cos eps| (n
    odd), with q = h / m_f and eps = h pi / (2 m_f) (Holmes and Lipo's |sin((m + n) pi / 2)|
    with the half-carrier delay: the m_f +- 2 sidebands are cos(pi / m_f), 1.1 % below
    theirs, and the even baseband harmonics are not zero: 0.45 % of the fundamental at
    order 2 for m_f = 21). The alpha axis carries leg a's, without the zero sequence (n a
    multiple of 3)."""
    pieces = exact_pieces()
    edges = np.array([pieces[0][0]] + [b for _, b, _ in pieces])
    alpha = np.array([v.real for *_, v in pieces])
    orders = np.arange(1, 2 * M_F + 6)
    measured = np.abs(constant_amplitudes(edges, alpha, T, orders))
    for h, amplitude in zip(orders, measured, strict=True):
        n = int(h - M_F * round(h / M_F))
        if n % 3 == 0:
            assert amplitude < 1e-12
            continue
        if abs(n) > 5:  # between the groups the pulse sums alias (J_n and J_{m_f - n} both count)
            continue
        assert amplitude == pytest.approx(abs(devices.spwm_harmonic_pu(int(h), M_F, M, HALF_DC)), rel=1e-9)
    assert measured[1] / measured[0] == pytest.approx(0.00447, abs=1e-5)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0.0, 1.0), min_size=1, max_size=9),
    st.lists(st.floats(0.0, 1.0), min_size=1, max_size=12),
)
def test_the_cuts_of_a_carrier_are_the_instants_and_the_grid_in_order(instants: list[float], grid: list[float]) -> None:
    symbols = ca.SX.sym("s", len(instants))
    cuts = merged(sorted_network([symbols[i] for i in range(len(instants))]), sorted(grid))
    values = np.asarray(ca.Function("cuts", [symbols], [ca.vertcat(*cuts)])(instants), dtype=float).ravel()
    assert np.array_equal(values, np.sort(np.concatenate([instants, grid])))


def test_the_exact_fourier_integral_of_a_broken_line_against_a_fine_trapezoid() -> None:
    rng = np.random.default_rng(0)
    t = np.sort(np.concatenate([[0.0, T], rng.uniform(0.0, T, 300)]))
    y = rng.normal(size=(3, len(t)))
    orders = np.arange(1, 60)
    fine = np.linspace(0.0, T, 400_001)
    reference = 2 / T * np.trapezoid(np.interp(fine, t, y[1]) * np.exp(-1j * W * orders[:, None] * fine), fine, axis=1)
    assert np.max(np.abs(linear_amplitudes(t, y, T, orders)[1] - reference)) < 2e-6
    one_row = linear_amplitudes(t, y[1], T, orders)
    assert np.max(np.abs(one_row - linear_amplitudes(t, y, T, orders)[1])) < 1e-14  # a row is its own signal
