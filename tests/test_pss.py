"""The periodic steady state (mgflow pss) against truths it does not compute itself: the
bridge law's average, the averaged model's power flow and eigenvalues, central differences
of the period map, quadratic convergence."""

from __future__ import annotations

import dataclasses
import itertools
import json
from typing import Any

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from conftest import CASES, droop_2dg_data, prepared
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow import devices
from mgflow.cli import main
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.modes import operating_point_modes
from mgflow.errors import CaseError
from mgflow.periodic import run
from mgflow.periodic.interleaved import fixed_sampling
from mgflow.periodic.period_map import build_period_functions
from mgflow.periodic.result import PssResult
from mgflow.periodic.run import prepare, pss
from mgflow.periodic.shooting import floquet, newton
from mgflow.periodic.spectrum import constant_amplitudes, linear_amplitudes

# The mismatch P(x) - x evaluates to no better than this (100 periods of the map from an
# orbit stay within 7.7e-13 of it): below it, convergence is not quadratic but done.
ROUND_OFF_PU = 1e-12


def assert_quadratic(mismatches: np.ndarray) -> None:
    """e_{k+1} <= C e_k^2 (C = 20) down to the round-off floor of the map."""
    for before, after in itertools.pairwise(mismatches):
        assert after <= max(20.0 * before**2, ROUND_OFF_PU)


@pytest.fixture(scope="module")
def switched_droop_2dg():
    case = mgflow.Case.from_dict(droop_2dg_data())
    return case, pss(prepared(case))


@pytest.fixture(scope="module")
def switched_3dg():
    case = mgflow.load_case(CASES / "pss_3dg.yaml")
    return case, pss(prepared(case))


@settings(max_examples=50, deadline=None)
@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(0.5, 3.0))
def test_legs_at_their_modulating_signals_make_the_reference(re: float, im: float, half_dc: float) -> None:
    legs = devices.phase_modulation(re, im, half_dc)
    assert abs(sum(legs)) < 1e-12  # no common mode asked of the legs
    alpha, beta = devices.bridge_voltage_pu(*legs, half_dc)
    assert alpha == pytest.approx(re, abs=1e-12) and beta == pytest.approx(im, abs=1e-12)


def test_a_switched_bridge_is_two_levels_whose_alpha_beta_has_the_six_vectors_of_2_3_v_dc() -> None:
    # (+, -, -): the alpha axis at 2/3 of v_dc (amplitude-invariant Clarke), no beta
    assert devices.bridge_voltage_pu(1.0, -1.0, -1.0, 1.5) == pytest.approx((2.0 / 3.0 * 2 * 1.5, 0.0))
    alpha, beta = devices.bridge_voltage_pu(1.0, 1.0, -1.0, 1.5)
    assert np.hypot(alpha, beta) == pytest.approx(2.0 / 3.0 * 2 * 1.5)
    assert devices.bridge_voltage_pu(1.0, 1.0, 1.0, 1.5) == pytest.approx((0.0, 0.0))


@pytest.mark.parametrize("name", ["hierarchical_12bus", "droop_12bus"])
def test_the_averaged_orbit_is_the_power_flow_and_its_multipliers_are_exp_lambda_t(name: str) -> None:
    """From three cycles of the flat start (Newton has to find the orbit); in droop_12bus the
    frequency is an unknown, and the period is one turn of DG1."""
    case = mgflow.load_case(CASES / f"{name}.yaml")
    prep = prepare(case)
    result = pss(prep, init="cycles:3")
    assert result.mismatch_history[0] > 1e-3
    angles = prep.problem.angle_states
    difference = result.x0 - prep.x_pf
    difference[angles] = np.angle(np.exp(1j * difference[angles]))
    assert np.max(np.abs(difference)) < 1e-8
    assert result.period_s * mgflow.solve(case).frequency_hz == pytest.approx(1.0, abs=1e-10)
    modes = operating_point_modes(build_model(case))
    mu = np.exp(np.asarray(modes.eigenvalues) * result.period_s)
    mu = mu[np.argsort(-np.abs(mu))]
    for m in result.multipliers:
        assert np.min(np.abs(mu - m)) < 1e-6
    assert result.stable and result.converged


def test_the_tangent_is_the_central_difference_of_the_period_map(switched_3dg) -> None:
    case, result = switched_3dg
    problem = prepared(case).problem
    v = np.random.default_rng(3).normal(size=len(result.x0))
    v = prepared(case).problem.reduction.basis @ v[problem.reduction.kept]
    _, tangent = problem.tangent(result.x0, v)
    eps = 1e-5
    central = (problem.period(result.x0 + eps * v) - problem.period(result.x0 - eps * v)) / (2 * eps)
    assert np.max(np.abs(central - tangent)) <= 1e-6 * np.max(np.abs(tangent))


def test_newton_converges_quadratically_on_the_switched_case(switched_3dg) -> None:
    _, result = switched_3dg
    e = np.array(result.mismatch_history)
    assert e[-1] <= 1e-10
    assert_quadratic(e)
    assert len(e) <= 6


def test_four_times_the_steps_moves_the_orbit_by_less_than_1e_6(switched_3dg) -> None:
    """The finer map's fixed point by chord iterations on the default map's Phi (the finer
    one is evaluated uncompiled: its compile would take minutes)."""
    case, result = switched_3dg
    prep = prepared(case)
    steps = prep.functions.steps_per_carrier
    finer = build_period_functions(
        dataclasses.replace(prep.bridges, steps_per_carrier=4 * steps), prep.ode, prep.bridges.carrier_s
    )
    assert finer.steps_per_carrier == 4 * steps
    red, p = prep.problem.reduction, prep.model.p_nominal
    basis = red.basis.toarray()
    jacobian = prep.problem.block_tangent(result.x0, basis)[red.kept] - np.eye(len(red.kept))
    x = result.x0.copy()
    for _ in range(8):
        r = prep.problem.residual(x, np.asarray(finer.period(x, p), dtype=float).ravel())
        if np.max(np.abs(r)) < 1e-11:
            break
        x = x - basis @ np.linalg.solve(jacobian, r)
    assert np.max(np.abs(r)) < 1e-11
    assert np.max(np.abs(x - result.x0)) < 1e-6


def test_the_multipliers_are_the_eigenvalues_of_a_central_difference_phi(switched_3dg) -> None:
    case, result = switched_3dg
    problem = prepared(case).problem
    red = problem.reduction
    eps = 1e-6
    columns = []
    for column in red.basis.T.toarray():
        plus, minus = problem.period(result.x0 + eps * column), problem.period(result.x0 - eps * column)
        columns.append((plus - minus)[red.kept] / (2 * eps))
    mu = np.linalg.eigvals(np.column_stack(columns))
    for m in result.multipliers:
        assert np.min(np.abs(mu - m)) < 1e-6


def test_the_switched_orbit_repeats_when_integrated_on(switched_3dg) -> None:
    case, result = switched_3dg
    problem = prepared(case).problem
    x = result.x0.copy()
    for _ in range(3):
        x = problem.period(x)
        x[problem.angle_states] -= 2 * np.pi
    # An unstable orbit (this one) drifts from round-off at rate max |mu| a period.
    assert np.max(np.abs(x - result.x0)) < 10 * 1e-10 * result.max_abs_multiplier**3


def test_the_switched_fundamental_is_near_the_power_flow_and_the_powers_are_shared(switched_3dg) -> None:
    case, result = switched_3dg
    pf = mgflow.solve(case)
    for unit in result.units:
        assert unit["p_kw"] == pytest.approx(pf.dgs[unit["id"]]["p_kw"], rel=0.25)
        assert 0.0 < unit["modulation_index"] < 1.0
    assert all(row["thd_pct"] > 0.1 for row in result.harmonics)  # the switching is there


def test_the_switched_fundamentals_approach_the_power_flow_as_the_carrier_rises() -> None:
    """pss_3dg at 5, 10 and 20 kHz: every node's fundamental phasor (order 1 of its alpha
    voltage) against the averaged model's phasor at the power-flow point."""
    data = yaml.safe_load((CASES / "pss_3dg.yaml").read_text())
    errors = []
    for f_carrier_hz in (5000.0, 10000.0, 20000.0):
        for dg in data["dgs"]:
            dg["converter"] = {"v_dc_v": 700, "f_carrier_hz": f_carrier_hz}
        case = mgflow.Case.from_dict(data)
        prep = prepare(case)
        result = pss(prep, floquet_count=1)
        orbit = result.orbit
        index = prep.model.output_index
        at_pf = np.asarray(prep.ode.outputs(0.0, prep.x_pf, prep.model.p_nominal), dtype=float).ravel()
        worst = 0.0
        for node in prep.model.net.node_ids:
            alpha = orbit.outputs[index[f"{node}.v_d"]]
            first = linear_amplitudes(orbit.t_s, alpha, orbit.period_s, np.array([1]))[0]
            phasor = at_pf[index[f"{node}.v_d"]] + 1j * at_pf[index[f"{node}.v_q"]]
            worst = max(worst, abs(first - phasor))
        errors.append(worst)
    assert errors[0] < 1e-3
    assert errors[0] > errors[1] > errors[2]


def test_the_thesis_9_unit_system_converges_quadratically_near_the_power_flow(pss_9dg_orbit) -> None:
    """pss_9dg (thesis ch. 4, 10 kHz carriers): Newton from the power flow, and every
    node's fundamental phasor against the averaged model's at the power-flow point."""
    case, result = pss_9dg_orbit
    e = np.array(result.mismatch_history)
    assert e[-1] <= 1e-10 and len(e) <= 5
    assert_quadratic(e)
    prep, orbit = prepared(case), result.orbit
    index = prep.model.output_index
    at_pf = np.asarray(prep.ode.outputs(0.0, prep.x_pf, prep.model.p_nominal), dtype=float).ravel()
    for node in prep.model.net.node_ids:
        first = linear_amplitudes(orbit.t_s, orbit.outputs[index[f"{node}.v_d"]], orbit.period_s, np.array([1]))[0]
        # asked: 1e-3; measured 2.6e-6, the Fourier integral of the step ends' straight lines
        assert abs(first - (at_pf[index[f"{node}.v_d"]] + 1j * at_pf[index[f"{node}.v_q"]])) < 1e-5


def test_with_no_phase_the_segmented_map_is_the_one_segment_map(switched_3dg) -> None:
    """Two formulations of one PWM: the interleaved map (held samples as states, a carrier
    period cut into segments) with every phase 0, against the mirrored one-segment map."""
    case, result = switched_3dg
    prep = prepared(case)
    steps = prep.functions.steps_per_carrier
    segmented = build_period_functions(
        prep.bridges, prep.ode, prep.bridges.carrier_s / steps, fixed_sampling(prep.bridges)
    )
    assert segmented.steps_per_period == prep.functions.steps_per_period
    p = prep.model.p_nominal
    held = np.asarray(prep.ode.reference(0.0, result.x0, p), dtype=float).ravel()  # replaced at t = 0
    y0 = np.concatenate([result.x0, held])
    n = len(result.x0)
    assert np.max(np.abs(np.asarray(segmented.period(y0, p)).ravel()[:n] - prep.problem.period(result.x0))) < 1e-12
    v = np.random.default_rng(2).normal(size=n)
    _, phi_v = segmented.tangent(y0, p, np.concatenate([v, np.zeros(len(held))]))
    _, reference = prep.problem.tangent(result.x0, v)
    assert np.max(np.abs(np.asarray(phi_v).ravel()[:n] - reference)) < 1e-10 * np.max(np.abs(reference))


def test_interleaved_carriers_converge_quadratically_near_the_power_flow() -> None:
    """pss_3dg at m_f = 100 with DG2's carrier at 120 degrees and DG3's at 240: the held
    samples join the states and Newton still converges quadratically."""
    data = yaml.safe_load((CASES / "pss_3dg.yaml").read_text())
    for dg, phase in zip(data["dgs"], (0.0, 120.0, 240.0), strict=True):
        dg["converter"].update(m_f=100, carrier_phase_deg=phase)
    prep = prepare(mgflow.Case.from_dict(data))
    result = pss(prep)
    e = np.array(result.mismatch_history)
    assert e[-1] <= 1e-10 and len(e) <= 6
    assert_quadratic(e)
    assert result.state_names[-2:] == ("DG3.held_alpha", "DG3.held_beta")
    index = prep.model.output_index
    at_pf = np.asarray(prep.ode.outputs(0.0, prep.x_pf[: prep.model.n_x], prep.model.p_nominal), dtype=float).ravel()
    for node in prep.model.net.node_ids:
        alpha = result.orbit.outputs[index[f"{node}.v_d"]]
        first = linear_amplitudes(result.orbit.t_s, alpha, result.period_s, np.array([1]))[0]
        assert abs(first - (at_pf[index[f"{node}.v_d"]] + 1j * at_pf[index[f"{node}.v_q"]])) < 1e-3
    assert all(np.isfinite(row["thd_pct"]) for row in result.harmonics)


def test_the_waveforms_phases_follow_a_b_c(switched_3dg) -> None:
    _, result = switched_3dg
    w = result.waveforms
    one = w["time_s"] <= result.period_s * (1 + 1e-12)
    t = w["time_s"][one]
    first = {
        phase: linear_amplitudes(t, w[f"B1.v{phase}_pu"][one], result.period_s, np.array([1]))[0] for phase in "abc"
    }
    # the positive sequence: b lags a by 120 degrees, c by 240 (to the accuracy of a straight
    # line through every second step, which is what the file keeps of pss_3dg)
    assert first["b"] / first["a"] == pytest.approx(np.exp(-2j * np.pi / 3), abs=1e-5)
    assert first["c"] / first["a"] == pytest.approx(np.exp(2j * np.pi / 3), abs=1e-5)
    total = w["DG1.ia_pu"] + w["DG1.ib_pu"] + w["DG1.ic_pu"]
    assert np.max(np.abs(total)) < 1e-12  # three wires: no zero sequence


def test_pss_on_the_command_line_reports_an_unstable_orbit_with_exit_5(tmp_path) -> None:
    out = tmp_path / "out"
    figures = tmp_path / "fig"
    run = CliRunner().invoke(
        main, ["pss", str(CASES / "pss_3dg.yaml"), "--json", "--out", str(out), "--plot", str(figures)]
    )
    assert run.exit_code == 5, run.output
    for name in ("currents", "floquet", "spectrum", "convergence"):
        assert (figures / f"{name}.png").read_bytes().startswith(b"\x89PNG")
    data = json.loads(run.stdout)
    assert data["converged"] and not data["floquet"]["stable"]
    assert len(data["floquet"]["multipliers"]) == 10
    assert set(data["units"]) == {"DG1", "DG2", "DG3"}
    header = (out / "waveforms.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time_s" and "B1.va_pu" in header and "DG1.ia_pu" in header
    assert (out / "spectrum.csv").read_text().splitlines()[0].startswith("order")


def _with_converter(**changes):
    data = yaml.safe_load((CASES / "pss_3dg.yaml").read_text())
    data["dgs"][1]["converter"].update(changes)
    return data


def test_overmodulation_names_the_unit_its_index_and_the_dc_voltage_it_needs() -> None:
    with pytest.raises(CaseError) as error:
        prepare(mgflow.Case.from_dict(_with_converter(v_dc_v=400.0)))
    assert error.value.row == "DG2" and "modulation index is" in str(error.value) and "v_dc_v >=" in str(error.value)


def test_a_carrier_that_is_not_a_multiple_of_f_star_names_the_two_nearest() -> None:
    data = _with_converter(f_carrier_hz=1060.0)
    del data["dgs"][1]["converter"]["m_f"]
    with pytest.raises(CaseError) as error:
        prepare(mgflow.Case.from_dict(data))
    assert "1050 Hz and 1100 Hz" in str(error.value) and error.value.row == "DG2"


def test_newton_that_does_not_converge_exits_1_with_its_history_and_the_worst_state() -> None:
    run = CliRunner().invoke(main, ["pss", str(CASES / "pss_3dg.yaml"), "--max-iter", "1"])
    assert run.exit_code == 1, run.output
    assert "did not reach 1e-10 p.u. in 1 iterations" in run.output and "periodicity of" in run.output


def test_an_orbit_that_overflows_within_a_period_is_reported_not_raised(tmp_path) -> None:
    """Table 4.1's kpc = 20 V/A against 1.8 mH sampled at 1050 Hz: the current loop's
    error grows tenfold a carrier period."""
    data = yaml.safe_load((CASES / "pss_3dg.yaml").read_text())
    for dg in data["dgs"]:
        dg["gains"]["kpc"] = 20.0
    path = tmp_path / "kpc20.yaml"
    path.write_text(yaml.safe_dump(data))
    run = CliRunner().invoke(main, ["pss", str(path)])
    assert run.exit_code == 1, run.output
    assert "grows without bound within one period" in run.output and "Traceback" not in run.output


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--init", "cycles:x"], "--init must be pf, flat or cycles:N"),
        (["--init", "cycles:0"], "--init must be pf, flat or cycles:N"),
    ],
)
def test_a_bad_start_is_refused_before_any_work(args: list[str], expected: str) -> None:
    run = CliRunner().invoke(main, ["pss", str(CASES / "pss_3dg.yaml"), *args])
    assert run.exit_code == 2 and expected in run.output


def test_a_switched_droop_island_finds_its_own_frequency_quadratically(switched_droop_2dg) -> None:
    case, result = switched_droop_2dg
    e = np.array(result.mismatch_history)
    assert e[-1] <= 1e-10 and len(e) <= 6
    assert_quadratic(e)
    pf = mgflow.solve(case)
    # the switching ripple moves the mean powers, and so the droop frequency, a little
    assert 1.0 / result.period_s == pytest.approx(pf.frequency_hz, rel=1e-6)
    assert 1.0 / result.period_s != pytest.approx(50.0, rel=1e-3)  # droop: not the nominal
    for unit in result.units:
        assert unit["p_kw"] == pytest.approx(pf.dgs[unit["id"]]["p_kw"], rel=1e-3)


def _sideband_phases(result: PssResult, unit_ids: list[str], m_f: int) -> dict[str, float]:
    """Per unit, arg c(m_f - 2) + 2 arg c(1) - m_f theta(0) of its bridge voltage (alpha + j
    beta, integrated exactly as the pulses it is): the first carrier band's m = 1, n = -2
    term, whose phase is m_f times the carrier's angle plus n times the reference's, less
    what the unit's own angle at t = 0 puts there."""
    orbit, names = result.orbit, list(result.state_names)
    phases = {}
    for k, unit in enumerate(unit_ids):
        v = orbit.bridge[2 * k] + 1j * orbit.bridge[2 * k + 1]
        c = constant_amplitudes(orbit.t_s, v, orbit.period_s, np.array([1, m_f - 2]))
        theta = result.x0[names.index(f"{unit}.delta")] if f"{unit}.delta" in names else 0.0
        phases[unit] = float(np.angle(np.exp(1j * (np.angle(c[1]) + 2 * np.angle(c[0]) - m_f * theta))))
    return phases


def test_each_droop_units_carrier_is_locked_to_its_own_angle(switched_droop_2dg) -> None:
    """Synchronous PWM: a unit's pulses are a function of its own angle, so the phase of its
    carrier sidebands, less m_f times its angle at t = 0 and n times its fundamental's, is
    the same for every unit. Locked to the first unit's angle instead, it would be m_f delta
    off (m_f delta, DG3's from DG1's, is 0.11 rad on droop_2dg; measured 1.2e-6)."""
    case, result = switched_droop_2dg
    ids = [str(dg["id"]) for dg in case.dgs]
    phases = _sideband_phases(result, ids, 100)
    names = list(result.state_names)
    offsets = [100 * result.x0[names.index(f"{unit}.delta")] for unit in ids[1:]]
    assert min(abs(o) for o in offsets) > 0.03  # the lock matters here
    assert max(phases.values()) - min(phases.values()) < 1e-5


def test_numbering_the_units_otherwise_changes_nothing_physical(switched_droop_2dg) -> None:
    """The first unit is the map's clock; with every carrier locked to its own unit's angle,
    another first unit is another Poincare section of the same orbit: the same period, the
    same bridge voltages' harmonics (exact Fourier integrals of their pulses) and the same
    multipliers (measured on droop_2dg: 4e-13, 4e-9, 2e-7)."""
    case, result = switched_droop_2dg
    data = droop_2dg_data()
    data["dgs"] = data["dgs"][1:] + data["dgs"][:1]
    other = pss(mgflow.Case.from_dict(data))
    assert other.period_s == pytest.approx(result.period_s, rel=1e-12)
    orders = np.arange(1, 3 * 100)

    def bridge_spectra(r: PssResult, ids: list[str]) -> dict[str, np.ndarray]:
        o = r.orbit
        return {u: np.abs(constant_amplitudes(o.t_s, o.bridge[2 * k], o.period_s, orders)) for k, u in enumerate(ids)}

    ours = bridge_spectra(result, [str(dg["id"]) for dg in case.dgs])
    theirs = bridge_spectra(other, [str(dg["id"]) for dg in data["dgs"]])
    for unit, amplitudes in ours.items():
        assert np.max(np.abs(amplitudes - theirs[unit])) < 1e-8
    leading = np.sort(np.abs(result.multipliers))[::-1][:4]
    assert np.sort(np.abs(other.multipliers))[::-1][:4] == pytest.approx(leading, abs=1e-5)


@pytest.mark.parametrize("init", ["cycles:3", "flat"])
def test_a_droop_island_from_far_builds_its_lock_anew_and_finds_the_same_orbit(
    droop_3dg_orbit, init: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """From the flat start the units' angles, and so their carriers, are far from the power
    flow's: the map is built anew where they are (on the way of the cycles, and, from flat,
    where a Newton iterate leaves it) and Newton ends on the orbit found from the power
    flow (measured: period 7e-14, bridge harmonics 5e-11, multipliers 1e-6; the maps' cuts
    differ, and so their round-off and steps)."""
    case, from_pf = droop_3dg_orbit  # conftest's: this island from its power flow, once a run
    own = prepared(case)  # the map that orbit was found on: a solve on it leaves it as it was
    at_pf = own.sampling
    stops: list[bool] = []
    samplings: list[Any] = []

    def spy(*args: Any) -> Any:
        report = newton(*args)
        stops.append(report.outside)
        return report

    def relocked(prep: Any, x: Any) -> Any:
        built = build_anew(prep, x)
        samplings.append(built.sampling)
        return built

    build_anew = run.relocked
    monkeypatch.setattr("mgflow.periodic.methods.nk.newton", spy)
    monkeypatch.setattr(run, "relocked", relocked)
    result = pss(own, init=init)
    assert samplings and all(sampling != at_pf for sampling in samplings)  # built anew
    if init == "flat":  # an iterate left the lock, and Newton went on in a map built there
        assert stops[0] and not stops[-1]
    assert_quadratic(np.array(result.mismatch_history))
    assert result.period_s == pytest.approx(from_pf.period_s, rel=1e-12)
    orders = np.arange(1, 300)
    for k in range(2 * len(case.dgs)):
        ours, theirs = (
            np.abs(constant_amplitudes(r.orbit.t_s, r.orbit.bridge[k], r.orbit.period_s, orders))
            for r in (from_pf, result)
        )
        assert np.max(np.abs(ours - theirs)) < 1e-9
    leading = np.sort(np.abs(from_pf.multipliers))[::-1][:4]
    assert np.sort(np.abs(result.multipliers))[::-1][:4] == pytest.approx(leading, abs=1e-5)


def test_a_stable_orbit_repeats_for_100_periods_of_the_plain_map(switched_droop_2dg) -> None:
    case, result = switched_droop_2dg
    assert result.stable
    problem = prepared(case).problem
    x = result.x0.copy()
    worst = 0.0
    for _ in range(100):
        x = problem.period(x)
        x[problem.angle_states] -= 2 * np.pi
        worst = max(worst, float(np.max(np.abs(x - result.x0))))
    assert worst < 10 * 1e-10


def test_a_5_percent_perturbation_decays_as_the_floquet_multipliers_say(pss_9dg_orbit, pss_9dg_phi) -> None:
    """pss_9dg: each reduced state moved by 5 % of itself, then the plain map for 150
    periods: from period 75 on the deviation is that of Phi^k (Phi's eigenvectors and
    multipliers; conftest's pss_9dg_phi, Phi formed whole at the orbit), and its decay rate
    is that of the dominant multipliers. Measured: Phi^75 gives period 150's deviation from
    period 75's to 7.4e-5 (8.9e-5 for 150 to 300; 1.4e-4 from period 50), the rate 0.97561
    a period, period 150's deviation 8e-4 of the first."""
    case, result = pss_9dg_orbit
    problem = prepared(case).problem
    red = problem.reduction
    signs = np.random.default_rng(1).choice([-1.0, 1.0], len(red.kept))
    x = result.x0 + red.basis @ (0.05 * np.abs(result.x0[red.kept]) * signs)
    deviations = []
    for _ in range(150):
        x = problem.period(x)
        x[problem.angle_states] -= 2 * np.pi
        deviations.append((x - result.x0)[red.kept])
    mu, vectors = np.linalg.eig(np.asarray(pss_9dg_phi)[red.kept])
    start, end = deviations[74], deviations[149]
    predicted = (vectors @ (mu**75 * np.linalg.solve(vectors, start))).real
    assert np.linalg.norm(predicted - end) < 1e-3 * np.linalg.norm(end)
    rate = (np.linalg.norm(end) / np.linalg.norm(start)) ** (1 / 75)
    leading = np.sort(np.abs(mu))[::-1]
    assert leading[2] - 1e-3 < rate < leading[0] + 1e-4
    assert np.linalg.norm(end) < 0.02 * np.linalg.norm(deviations[0])


def test_the_thesis_resonance_case_is_stable_averaged_and_unstable_switched(
    resonance_orbit, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Thesis ch. 1, Case I (Fig. 1.13): the fundamental-frequency model is stable, the
    switched one at m_f = 39 is not. The command reads the file and reports the orbit with
    its exit code; the orbit it reports is the run's one solve of the case (conftest's
    resonance_orbit, the largest multiplier among those it computes), not a second."""
    case, orbit = resonance_orbit
    assert operating_point_modes(build_model(case)).max_real_part < 0.0
    asked: list[mgflow.Case] = []

    def solved(read: mgflow.Case, **options: Any) -> PssResult:
        asked.append(read)
        return orbit

    monkeypatch.setattr(run, "pss", solved)
    command = CliRunner().invoke(main, ["pss", str(CASES / "resonance_3dg.yaml"), "--json"])
    assert [c.to_dict() for c in asked] == [case.to_dict()]  # the command's case is the file's
    assert command.exit_code == 5, command.output
    data = json.loads(command.stdout)
    assert data["converged"] and data["floquet"]["max_abs"] > 1.0
    assert data["mismatch_history"][-1] < 1e-10


def test_a_carrier_given_twice_is_refused() -> None:
    with pytest.raises(CaseError) as error:
        prepare(mgflow.Case.from_dict(_with_converter(f_carrier_hz=1050.0)))
    assert "m_f or as f_carrier_hz" in str(error.value) and error.value.row == "DG2"


def test_converters_on_two_carriers_are_refused() -> None:
    with pytest.raises(CaseError) as error:
        prepare(mgflow.Case.from_dict(_with_converter(m_f=23)))
    assert "share one carrier" in str(error.value) and "DG2: m_f 23" in str(error.value)


def test_jacobi_davidson_finds_the_multipliers_of_phi_formed_whole(switched_3dg) -> None:
    case, result = switched_3dg
    problem = prepared(case).problem
    found, products, residual = floquet(problem, result.x0, 10, dense_max=0)
    assert residual <= 1e-10
    for m in result.multipliers:
        assert np.min(np.abs(found - m)) < 1e-9
    assert products < len(problem.reduction.kept)  # fewer products than Phi whole
