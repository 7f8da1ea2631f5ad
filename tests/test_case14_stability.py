"""MATPOWER's case14 as mgflow converts it is unstable, and that is the model's truth, not a
numerical artefact: its rightmost mode, +7.6e-5 +- j omega* 1/s, is a dc current circulating
in the loop 4-7-9 of lossless (r = 0) branches whose taps (0.978, 0.969) do not multiply to
one. A linearisation by finite differences (not CasADi's derivatives) and a brute-force
integration of the nonlinear model both give that rate; `modes` says so when it exits 5, and
what it says (a resistance in the loop's branches damps it) holds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from click.testing import CliRunner
from conftest import CASES

from mgflow import load_case
from mgflow.cli import main
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.modes import operating_point_modes, reduced_state_matrix, reduction, state_matrix
from mgflow.dynamics.operating_point import accurate_power_flow, power_flow_point
from mgflow.dynamics.stability import MARGINAL_RATE_PER_S, growing_multipliers

CASE14 = CASES / "case14.m"
LOOP = ("BR8", "BR9", "BR15")  # 4-7 (tap 0.978), 4-9 (tap 0.969), 7-9


@pytest.fixture(scope="module")
def linearised():
    case = load_case(CASE14)
    model = build_model(case)
    x, z = power_flow_point(model, accurate_power_flow(case))
    red = reduction(model)
    a_r = reduced_state_matrix(state_matrix(model, x, z, model.p_nominal), red)
    values, left, right = scipy.linalg.eig(a_r, left=True, right=True)
    k = int(np.argmax(values.real))
    return model, x, z, red, a_r, values[k], left[:, k], right[:, k]


def _finite_difference_state_matrix(model, x, z, p, h=1e-5):
    """f_x - f_z g_z^-1 g_x by central differences of f and g alone."""

    def columns(point, other, as_x):
        out_f, out_g = [], []
        for j in range(len(point)):
            step = h * max(1.0, abs(point[j]))
            e = np.zeros(len(point))
            e[j] = step
            plus = model.derivatives(point + e, other, p) if as_x else model.derivatives(other, point + e, p)
            minus = model.derivatives(point - e, other, p) if as_x else model.derivatives(other, point - e, p)
            out_f.append((plus[0] - minus[0]) / (2 * step))
            out_g.append((plus[1] - minus[1]) / (2 * step))
        return np.column_stack(out_f), np.column_stack(out_g)

    fx, gx = columns(x, z, True)
    fz, gz = columns(z, x, False)
    return fx - fz @ np.linalg.solve(gz, gx)


def test_the_growing_mode_is_well_conditioned_and_a_second_linearisation_gives_it(linearised):
    model, x, z, red, a_r, lam, left, right = linearised
    omega = model.net.omega_nom_rad_s
    assert lam.real > 50 * MARGINAL_RATE_PER_S and abs(abs(lam.imag) - omega) < 1e-3 * omega
    # Bauer-Fike for one simple eigenvalue: rounding a_r moves it by about kappa eps ||a_r||
    kappa = np.linalg.norm(left) * np.linalg.norm(right) / abs(left.conj() @ right)
    assert kappa * np.finfo(float).eps * np.linalg.norm(a_r, 2) < 1e-3 * lam.real
    a_fd = reduced_state_matrix(_finite_difference_state_matrix(model, x, z, model.p_nominal), red)
    values_fd = scipy.linalg.eigvals(a_fd)
    assert values_fd[np.argmax(values_fd.real)].real == pytest.approx(lam.real, rel=1e-4)


def test_a_brute_force_integration_grows_at_the_mode_s_rate(linearised):
    """The nonlinear model integrated by the implicit midpoint rule (which damps no
    oscillation: its rate for lambda is ln|(1 + lambda h/2) / (1 - lambda h/2)| / h) from the
    equilibrium nudged along the mode; the mode's amplitude, read by its left eigenvector,
    grows at that rate."""
    model, x_eq, z_eq, red, _, lam, left, right = linearised
    p, h, t_end = model.p_nominal, 4e-4, 1.0
    w = left.conj() / (left.conj() @ right)
    x = x_eq + 1e-6 * (red.basis @ right).real
    z = model.solve_algebraic(x, z_eq, p)
    fx, fz, gx, gz = (block.toarray() for block in model.jacobian_blocks(x_eq, z_eq, p))
    n_x = model.n_x
    lu = scipy.linalg.lu_factor(np.block([[np.eye(n_x) - h / 2 * fx, -h * fz], [gx / 2, gz]]))
    times, amplitudes = [0.0], [abs(w @ (x - x_eq)[red.kept])]
    every = round(0.1 / h)
    for step in range(1, round(t_end / h) + 1):
        x1, z_mid = x.copy(), z.copy()
        for _ in range(20):  # Newton on the midpoint equations, with the equilibrium's Jacobian
            f, g = model.derivatives((x + x1) / 2, z_mid, p)
            d = scipy.linalg.lu_solve(lu, np.concatenate([x1 - x - h * f, g]))
            x1, z_mid = x1 - d[:n_x], z_mid - d[n_x:]
            if np.max(np.abs(d)) < 1e-15 * np.max(np.abs(x1)):
                break
        x, z = x1, z_mid
        if step % every == 0:
            times.append(step * h)
            amplitudes.append(abs(w @ (x - x_eq)[red.kept]))
    rate = np.polyfit(times, np.log(amplitudes), 1)[0]
    midpoint_rate = math.log(abs((1 + lam * h / 2) / (1 - lam * h / 2))) / h
    assert rate == pytest.approx(midpoint_rate, rel=0.02)
    assert midpoint_rate == pytest.approx(lam.real, rel=0.01)


def _modes_exit(args):
    result = CliRunner().invoke(main, ["modes", *map(str, args)])
    return result.exit_code, result.output


def test_modes_exits_5_saying_which_mode_grows_and_why(tmp_path):
    code, output = _modes_exit([CASE14])
    assert code == 5
    assert "1 mode grows: 7.612e-05 +- 314.2j 1/s (50.000 Hz, a factor e in 3.65 h) in BR9.i.q" in output
    assert f"loop of lossless (r = 0) branches {', '.join(LOOP)}, it is a dc current" in output


@pytest.mark.parametrize(("branches", "stable"), [(LOOP, True), (("BR10", "BR14"), False)])
def test_a_resistance_in_the_loop_s_branches_damps_it_and_elsewhere_not(branches, stable):
    case = load_case(CASE14).with_values({f"{b}.r_pu": 1e-6 for b in branches})
    sigma = operating_point_modes(build_model(case)).max_real_part
    assert (sigma < -MARGINAL_RATE_PER_S) == stable


def test_the_growing_multipliers_are_named_by_their_rank():
    period_s = 0.02
    rates = np.array([3.0, 2 * MARGINAL_RATE_PER_S, 0.5 * MARGINAL_RATE_PER_S, -1.0])
    text = growing_multipliers(np.exp(rates * period_s) * np.exp(1j * np.array([0.0, 1.0, 2.0, 3.0])), period_s)
    assert text == "ln|mu| / T = 3 1/s, a factor e in 0.333 s; 2 of the 4 multipliers computed grow: #1, #2"
