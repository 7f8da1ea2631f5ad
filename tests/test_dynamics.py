"""The averaged time-domain model against the power flow, a finite-difference linearisation,
and its own physics (equilibrium, invariants, events that end in another power flow)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import CASES, make_case

import mgflow
from mgflow.cli import main
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.events import Event, read_events
from mgflow.dynamics.modes import modes_at, operating_point_modes, reduction
from mgflow.dynamics.simulate import initial_point, simulate
from mgflow.dynamics.validate import TOLERANCES, validate

VALIDATED = ["hierarchical_12bus.yaml", "droop_12bus.yaml", "lab_3dg.yaml"]


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def hierarchical():
    return build_model(mgflow.load_case(CASES / "hierarchical_12bus.yaml"))


@pytest.mark.parametrize("name", VALIDATED)
def test_the_power_flow_solution_is_an_equilibrium(name):
    model = build_model(mgflow.load_case(CASES / name))
    x, z = initial_point(model, "pf")
    f, g = model.derivatives(x, z, model.p_nominal)
    assert np.max(np.abs(f)) <= 1e-8
    assert np.max(np.abs(g)) <= 1e-10
    run = simulate(model, 0.5)
    assert np.max(np.abs(run.x - x)) <= 1e-8
    assert np.max(np.abs(model.derivatives(run.x, run.z, run.p)[0])) <= 1e-8


@pytest.mark.parametrize("name", VALIDATED)
def test_the_simulated_steady_state_from_the_flat_start_is_the_power_flow(name):
    result = validate(mgflow.load_case(CASES / name))
    for key, tol in TOLERANCES.items():
        assert result.max_error[key] <= tol, key
    # It is a transient, not a copy: the start is far from the answer.
    assert result.simulated_s >= 10.0


def _grid_feeder_with_filter():
    case = mgflow.load_case(CASES / "grid_feeder.yaml")
    return case.with_values([("DG5", "filter.r_ohm", 0.01), ("DG5", "filter.l_mh", 0.3), ("DG5", "filter.c_uf", 50.0)])


def test_a_grid_connected_case_with_every_source_kind_validates_and_keeps_kirchhoff():
    """Slack, pv and pq sources, a line capacitance, exponential and frequency-dependent
    loads, an RL load at a node where only inductors and the pq source's current meet."""
    case = _grid_feeder_with_filter()
    model = build_model(case)
    assert model.node_kind.count("inductive") == 1 and "source" in model.node_kind
    result = validate(case)
    for key, tol in TOLERANCES.items():
        assert result.max_error[key] <= tol, key
    run = simulate(model, 0.5, events=[Event(0.1, "load", "LD5", {"scale": 1.5})])
    assert np.max(np.abs(model.invariant_matrix() @ run.x)) <= 1e-10


@pytest.mark.parametrize("ratio, shift_deg", [(1.05, 0.0), (0.95, 3.0)])
def test_a_charged_transformer_branch_is_in_equilibrium_at_the_power_flow(ratio, shift_deg):
    """A tapped branch with charging: its from half sits behind the ideal transformer (b / 2
    |t|^2 at the from node, as MATPOWER's y_ff), in the time domain as in the power flow, so
    the power-flow point is an equilibrium and the flat start settles there."""
    case = _grid_feeder_with_filter()
    case = case.with_values([("L01", "tap_ratio", ratio), ("L01", "shift_deg", shift_deg), ("L01", "c_uf", 400.0)])
    model = build_model(case)
    x, z = initial_point(model, "pf")
    f, g = model.derivatives(x, z, model.p_nominal)
    assert np.max(np.abs(f)) <= 1e-8 and np.max(np.abs(g)) <= 1e-10
    result = validate(case)
    for key, tol in TOLERANCES.items():
        assert result.max_error[key] <= tol, key


def _variant(name):
    if name == "mixed control":  # hierarchical_12bus with DG4 and DG5 on plain droop
        data = mgflow.load_case(CASES / "hierarchical_12bus.yaml").to_dict()
        for dg in data["dgs"][3:]:
            dg["control"] = "droop"
        data["secondary"]["voltage"] = data["secondary"]["voltage"][:2]
    else:  # lab_3dg with the filter capacitors on the network buses
        data = mgflow.load_case(CASES / "lab_3dg.yaml").to_dict()
        for dg in data["dgs"]:
            dg.pop("feeder")
    return mgflow.Case.from_dict(data, name)


@pytest.mark.parametrize("name", ["mixed control", "no feeders"])
def test_variants_validate(name):
    result = validate(_variant(name))
    for key, tol in TOLERANCES.items():
        assert result.max_error[key] <= tol, key


def test_a_unit_without_feeder_trips_and_leaves_its_filter_capacitor_on_the_bus():
    case = _variant("no feeders")
    model = build_model(case)
    table = _steady(model, [Event(0.1, "disconnect", "DG2")], 30.0)
    data = case.to_dict()
    c_uf = data["dgs"][1]["filter"]["c_uf"]
    data["dgs"] = [dg for dg in data["dgs"] if dg["id"] != "DG2"]
    # The capacitor as a bus shunt: B = omega* C, in kvar at 1 p.u. (0.4 kV line to line).
    data["buses"][1]["bs_kvar"] = 2 * np.pi * 50 * c_uf * 1e-6 * 400.0**2 / 1e3
    _assert_matches(table, mgflow.solve(mgflow.Case.from_dict(data, case.source)))


def test_validate_command_prints_the_table_and_json_gives_the_worst_errors():
    out = invoke("validate", CASES / "lab_3dg.yaml")
    assert out.exit_code == 0, out.output
    assert "error |V|" in out.output and "passed" in out.output
    data = json.loads(invoke("validate", CASES / "droop_12bus.yaml", "--json").output)
    assert set(data["max_error"]) == {"v_pu", "angle_deg", "frequency_pu", "pq_pu"}
    assert data["passed"] and len(data["buses"]) == 12 and len(data["dgs"]) == 6


def _fd_state_matrix(model, x, z, p, h=1e-6):
    """Central differences of the ODE with the algebraic variables solved at each point."""
    a = np.zeros((model.n_x, model.n_x))
    for j in range(model.n_x):
        step = np.zeros(model.n_x)
        step[j] = h
        up = model.derivatives(x + step, model.solve_algebraic(x + step, z, p), p)[0]
        down = model.derivatives(x - step, model.solve_algebraic(x - step, z, p), p)[0]
        a[:, j] = (up - down) / (2 * h)
    return a


@pytest.mark.parametrize("name", ["hierarchical_12bus.yaml", "lab_3dg.yaml"])
def test_eigenvalues_match_a_finite_difference_linearisation(name):
    model = build_model(mgflow.load_case(CASES / name))
    x, z = initial_point(model, "pf")
    p = model.p_nominal
    modes = modes_at(model, x, z, p)
    red = reduction(model)
    fd = np.linalg.eigvals(_fd_state_matrix(model, x, z, p)[red.kept] @ red.basis)
    fd = fd[np.lexsort((-fd.imag, -fd.real))]
    # The slow modes that decide stability, each to 1e-4 of its magnitude.
    for lam in modes.eigenvalues[:20]:
        nearest = fd[np.argmin(np.abs(fd - lam))]
        assert abs(nearest - lam) <= 1e-4 * max(abs(lam), 1.0)


def test_the_structural_zeros_are_exactly_the_invariants(hierarchical):
    x, z = initial_point(hierarchical, "pf")
    # Three nodes where only inductors meet (two equations each) and the angle reference.
    assert len(hierarchical.invariants) == 7
    c = hierarchical.invariant_matrix()
    from mgflow.dynamics.modes import state_matrix

    a = state_matrix(hierarchical, x, z, hierarchical.p_nominal)
    assert np.max(np.abs(c @ a)) <= 1e-9 * np.max(np.abs(a))
    assert np.min(np.abs(operating_point_modes(hierarchical).eigenvalues)) > 1e-3


def _droop_gain_scaled(factor):
    """droop_12bus with unit DG3's P-omega droop gain multiplied by factor."""
    case = mgflow.load_case(CASES / "droop_12bus.yaml")
    return case.with_values([("DG3", "kp", case.dgs[2]["kp"] * factor)])


def test_a_large_droop_gain_makes_the_case_unstable_and_the_simulation_grows(tmp_path):
    stable = build_model(_droop_gain_scaled(100.0))
    unstable = build_model(_droop_gain_scaled(300.0))
    assert operating_point_modes(stable).stable()
    modes = operating_point_modes(unstable)
    assert not modes.stable()
    assert modes.top_states(0, 1)[0][0].startswith("DG3.")  # the unit's own mode
    growth = modes.max_real_part

    def deviation(model, t_end):
        x, z = initial_point(model, "pf")
        kick = x.copy()
        kick[model.state_index["DG3.p_pu"]] += 1e-4
        run = simulate(model, t_end, x0=kick, z0=z, dt_out_s=t_end)
        return np.max(np.abs(run.x - x))

    t_end = 8.0 / growth
    assert deviation(unstable, t_end) >= 100 * 1e-4  # e^8 ~ 3000 times the kick in theory
    assert deviation(stable, 2.0) <= 1e-4

    path = tmp_path / "unstable.yaml"
    case = _droop_gain_scaled(300.0).to_dict()
    import yaml

    path.write_text(yaml.safe_dump(case))
    (tmp_path / "12bus").symlink_to(CASES / "12bus")
    out = invoke("modes", path)
    assert out.exit_code == 5 and "UNSTABLE" in out.output
    out = invoke("simulate", path, "--t-end", "0.1")
    assert out.exit_code == 0 and "the operating point is unstable" in out.output
    out = invoke("modes", CASES / "droop_12bus.yaml")
    assert out.exit_code == 0 and "stable" in out.output


def _steady(model, events, t_end):
    run = simulate(model, t_end, events=events, rtol=1e-10, atol=1e-12, dt_out_s=0.5)
    table = run.table()
    # Settled: magnitudes, powers and frequency no longer move (angles turn in the omega*
    # frame when the frequency is off-nominal; a tripped unit's filter node has no voltage).
    for name, values in table.items():
        if name != "time_s" and not name.endswith("angle_deg") and not np.isnan(values[-1]):
            assert abs(values[-1] - values[-2]) <= 1e-8, name
    return table


def _assert_matches(table, pf, tol=1e-6):
    for bus in pf.buses:
        assert abs(table[f"{bus['id']}.v_pu"][-1] - bus["v_pu"]) <= tol
    for dg in pf.dgs:
        assert abs(table[f"{dg['id']}.p_kw"][-1] - dg["p_kw"]) <= tol * 10
    assert abs(table["frequency_hz"][-1] - pf.frequency_hz) <= tol * 50


def test_after_a_load_step_the_model_settles_at_the_power_flow_of_the_new_load():
    case = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    model = build_model(case)
    table = _steady(model, [Event(0.2, "load", "L4", {"p_kw": 20.0, "q_kvar": 10.0})], 40.0)
    _assert_matches(table, mgflow.solve(case.with_values([("L4", "p_kw", 20.0), ("L4", "q_kvar", 10.0)])))


def test_a_tripped_unit_leaves_the_power_flow_without_it_and_kirchhoff_holds():
    case = mgflow.load_case(CASES / "droop_12bus.yaml")
    model = build_model(case)
    run = simulate(model, 0.3, events=[Event(0.1, "disconnect", "DG5")])
    c = model.invariant_matrix()
    assert np.max(np.abs(c @ run.x)) <= 1e-10  # the flux redistributed, no current lost at B9
    table = _steady(model, [Event(0.1, "disconnect", "DG5")], 40.0)
    data = case.to_dict()
    data["dgs"] = [dg for dg in data["dgs"] if dg["id"] != "DG5"]
    without = mgflow.solve(mgflow.Case.from_dict(data, case.source))
    _assert_matches(table, without)
    assert abs(table["DG5.p_kw"][-1]) <= 1e-12


def test_with_the_secondary_off_the_units_fall_back_to_droop():
    hier = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    table = _steady(build_model(hier), [Event(0.0, "secondary", "off")], 40.0)
    droop = mgflow.solve(mgflow.load_case(CASES / "droop_12bus.yaml"))
    _assert_matches(table, droop)
    assert table["frequency_hz"][-1] < 50.0 - 1e-3


def test_simulate_command_writes_the_documented_columns_and_plots(tmp_path):
    out = invoke(
        "simulate", CASES / "hierarchical_12bus.yaml", "--t-end", "1", "--events",
        CASES / "events" / "load_step_12bus.yaml", "--out", tmp_path, "--plot", tmp_path, "--dt-out", "0.01",
    )  # fmt: skip
    assert out.exit_code == 0, out.output
    header = (tmp_path / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:2] == ["time_s", "frequency_hz"]
    assert {"B4.v_pu", "B4.angle_deg", "DG1.c.v_pu", "DG3.p_kw", "DG3.q_kvar"} <= set(header)
    data = np.loadtxt(tmp_path / "timeseries.csv", delimiter=",", skiprows=1)
    assert data[0, 0] == 0.0 and data[-1, 0] == 1.0
    pf = mgflow.solve(mgflow.load_case(CASES / "hierarchical_12bus.yaml"))
    first = dict(zip(header, data[0], strict=True))
    # Row 0 is the power flow, in its reference and units.
    assert abs(first["B4.angle_deg"] - pf.buses["B4"]["angle_deg"]) <= 1e-6
    assert abs(first["DG3.p_kw"] - pf.dgs["DG3"]["p_kw"]) <= 1e-6
    for png in ("frequency", "voltages", "units_p", "units_q"):
        assert (tmp_path / f"{png}.png").stat().st_size > 10_000


def test_bad_events_and_cases_without_filters_are_named(tmp_path):
    bad = tmp_path / "events.yaml"
    bad.write_text("events:\n  - {t_s: 0.5, load: L4, p_kw: 2}\n  - {t_s: 1, lode: L4}\n")
    with pytest.raises(mgflow.CaseError, match=r"events\[#2\]"):
        read_events(bad)
    bad.write_text("events:\n  - {t_s: 0.5, load: NOPE, p_kw: 2}\n")
    out = invoke("simulate", CASES / "lab_3dg.yaml", "--t-end", "1", "--events", bad)
    assert out.exit_code == 2 and "no load 'NOPE'" in out.output
    bad.write_text("events:\n  - {t_s: 0.5, load: R1, p_kw: 2}\n")
    out = invoke("simulate", CASES / "lab_3dg.yaml", "--t-end", "1", "--events", bad)
    assert out.exit_code == 2 and "impedance load" in out.output
    bad.write_text("events:\n  - {t_s: 0.5, inject: PCC1, i_pu: 0.01}\n")
    with pytest.raises(mgflow.CaseError, match=r"an inject event needs f_hz"):
        read_events(bad)
    bad.write_text("events:\n  - {t_s: 0.5, inject: NOPE, i_pu: 0.01, f_hz: 300}\n")
    out = invoke("simulate", CASES / "lab_3dg.yaml", "--t-end", "1", "--events", bad)
    assert out.exit_code == 2 and "'NOPE': no such node" in out.output
    out = invoke("modes", CASES / "grid_feeder.yaml")
    assert out.exit_code == 2 and "dgs[DG5].filter.l_mh" in out.output


def test_modes_command_lists_damping_and_participation_and_plots(tmp_path):
    out = invoke("modes", CASES / "hierarchical_12bus.yaml", "--count", "5", "--plot", tmp_path)
    assert out.exit_code == 0, out.output
    assert "damping" in out.output and "largest participation" in out.output
    assert (tmp_path / "eigenvalues.png").stat().st_size > 10_000
    data = json.loads(invoke("modes", CASES / "lab_3dg.yaml", "--json").output)
    assert data["stable"] and len(data["modes"]) == 10
    for mode in data["modes"]:
        assert mode["real"] <= data["max_real_part"] + 1e-12


def test_participation_factors_are_the_eigenvalue_sensitivities_to_the_diagonal(hierarchical):
    from mgflow.dynamics.modes import state_matrix

    x, z = initial_point(hierarchical, "pf")
    modes = modes_at(hierarchical, x, z, hierarchical.p_nominal)
    red = reduction(hierarchical)
    a = state_matrix(hierarchical, x, z, hierarchical.p_nominal)[red.kept] @ red.basis
    for mode in modes.dominant(4):
        lam = modes.eigenvalues[mode]
        for name, _ in modes.top_states(mode, 2):
            k = modes.state_names.index(name)
            h = 1e-7 * max(1.0, abs(a[k, k]))
            shifted = a.copy()
            shifted[k, k] += h
            moved = np.linalg.eigvals(shifted)
            sensitivity = (moved[np.argmin(np.abs(moved - lam))] - lam) / h
            assert abs(sensitivity - modes.participation[k, mode]) <= 1e-4
            assert modes.participation_of(mode)[k] == modes.participation[k, mode]


def _with_margin(margin):
    case = mgflow.load_case(CASES / "lab_3dg.yaml")
    data = case.to_dict()
    data["opf"]["min_damping_per_s"] = margin
    return mgflow.Case.from_dict(data, case.source)


def test_the_eopf_stability_margin_binds_and_the_chosen_gains_are_stable():
    from mgflow.opf.optimize import optimize

    free = optimize(mgflow.load_case(CASES / "lab_3dg.yaml"))
    case = _with_margin(1.0)
    unconstrained = operating_point_modes(build_model(case.with_values(free.settings())))
    assert unconstrained.max_real_part > -1.0  # the plain optimum is slower than the margin asks
    result = optimize(case)
    assert result.optimal and result.stability["met"]
    # Independently: the modes of the case run with the chosen settings.
    assert operating_point_modes(build_model(case.with_values(result.settings()))).max_real_part <= -1.0
    assert result.objective >= free.objective - 1e-9 * max(1.0, free.objective)
    assert result.check["passed"] and result.check["max_real_part"] <= -1.0
    # mgflow check recomputes the modes: the plain optimum fails the margin.
    from mgflow.opf.optimize import check_result

    report = check_result(free.to_dict(), case)
    assert not report["passed"] and "rightmost mode" in report["problems"][0]


def test_an_unreachable_margin_is_reported_infeasible():
    from mgflow.opf.optimize import optimize

    result = optimize(_with_margin(2.5))
    assert result.status == "infeasible" and "stability margin" in result.message


def test_a_series_rl_circuit_follows_its_closed_form_after_a_load_step():
    """Stiff source -> RL line -> RL load, the load's admittance doubled at t = 0: one
    current, i(t) = i_inf + (i_0 - i_inf) exp(lambda t), lambda = -R/L - j omega* (dq frame)."""
    from conftest import make_case

    case = make_case(
        buses=[{"id": "B0"}, {"id": "B1"}],
        lines=[{"id": "L01", "from": "B0", "to": "B1", "r_ohm": 0.1, "l_mh": 1.0}],
        loads=[{"id": "RL", "bus": "B1", "r_ohm": 16.0, "l_mh": 20.0}],
        sources=[{"id": "GRID", "bus": "B0", "kind": "slack", "v_pu": 1.0}],
    )
    model = build_model(case)
    assert model.node_kind == ["source", "inductive"]
    omega, z_base = 2 * np.pi * 50, 16.0
    z_line = (0.1 + 1j * omega * 1e-3) / z_base
    z_load = (16.0 + 1j * omega * 20e-3) / z_base
    i_0, i_inf = 1.0 / (z_line + z_load), 1.0 / (z_line + z_load / 2)
    resistance = (0.1 + 16.0 / 2) / z_base
    inductance_s = (1e-3 + 20e-3 / 2) / z_base  # p.u. reactance per omega, in s
    lam = -resistance / inductance_s - 1j * omega
    i_line = model.state_index["L01.i.d"]
    for t in (2e-4, 1e-3, 5e-3, 2e-2):
        run = simulate(model, t, events=[Event(0.0, "load", "RL", {"scale": 2.0})], rtol=1e-11, atol=1e-13, dt_out_s=t)
        expected = i_inf + (i_0 - i_inf) * np.exp(lam * t)
        got = run.x[i_line] + 1j * run.x[i_line + 1]
        assert abs(got - expected) <= 1e-7 * abs(i_inf)


def test_time_domain_keys_are_refused_where_they_do_not_apply():
    lab = mgflow.load_case(CASES / "lab_3dg.yaml")
    grid = mgflow.load_case(CASES / "grid_feeder.yaml")
    with pytest.raises(mgflow.CaseError, match=r"loads\[R1\]\.time_constant_s: .*power loads only"):
        lab.with_values([("R1", "time_constant_s", 0.1)])
    with pytest.raises(mgflow.CaseError, match=r"sources\[GRID\]\.p_control: .*slack"):
        grid.with_values([("GRID", "p_control.kp", 1.0)])
    with pytest.raises(mgflow.CaseError, match=r"sources\[BAT3\]\.time_constant_s: .*pv"):
        grid.with_values([("BAT3", "time_constant_s", 0.1)])
    with pytest.raises(mgflow.CaseError, match=r"dgs\[DG1\]\.gains\.kiv: must be > 0"):
        lab.with_values([("DG1", "gains.kiv", 0.0)])
    # A voltage-restoration controller without integral action cannot hold what the power flow assumes.
    hier = mgflow.load_case(CASES / "hierarchical_12bus.yaml").to_dict()
    hier["secondary"]["voltage"][0]["ki"] = 0.0
    with pytest.raises(mgflow.CaseError, match=r"secondary.voltage\[B3\]\.ki"):
        build_model(mgflow.Case.from_dict(hier, "no-integrator"))


def test_units_tripped_one_after_another_stay_off_and_the_rest_is_the_power_flow_without_them():
    case = mgflow.load_case(CASES / "droop_12bus.yaml")
    model = build_model(case)
    events = [Event(0.1, "disconnect", "DG4"), Event(0.3, "disconnect", "DG5")]
    table = _steady(model, events, 40.0)
    after = table["time_s"] > 0.1
    assert np.max(np.abs(table["DG4.p_kw"][after])) <= 1e-9  # not woken by the second trip
    assert np.max(np.abs(table["DG4.q_kvar"][after])) <= 1e-9
    data = case.to_dict()
    data["dgs"] = [dg for dg in data["dgs"] if dg["id"] not in ("DG4", "DG5")]
    _assert_matches(table, mgflow.solve(mgflow.Case.from_dict(data, case.source)))


def test_tripping_every_unit_of_an_island_is_refused_before_the_run(tmp_path):
    events = tmp_path / "all.yaml"
    events.write_text("events:\n" + "".join(f"  - {{t_s: {0.1 * k}, disconnect: DG{k}}}\n" for k in range(1, 4)))
    result = invoke("simulate", CASES / "lab_3dg.yaml", "--t-end", "1", "--events", events)
    assert result.exit_code == 2
    assert "no grid-forming unit or slack/pv source is left" in result.output and "all.yaml" in result.output


def test_with_every_unit_off_a_pv_source_holds_the_frequency():
    case = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    model = build_model(case)
    run = simulate(model, 0.6, events=[Event(0.05 * k, "disconnect", f"DG{k}") for k in range(1, 6)])
    frequency = run.table()["frequency_hz"]
    assert np.all(np.isfinite(frequency))


def test_the_synthetic_feeders_as_a_share_of_the_unit_base_give_stable_droop_units():
    """The docstring of mgflow.cases.synthetic: the fixed 0.5 ohm feeder is too stiff a
    coupling for units of several hundred kVA at 11 kV (unstable power-sharing modes), 5 %
    of the unit's impedance base is not; the unstable mode is a droop mode (angle, P, Q)."""
    from mgflow.cases import synthetic

    stiff = operating_point_modes(build_model(synthetic(40, 4, seed=1)))
    k = stiff.dominant(1)[0]
    assert stiff.max_real_part > 10.0
    assert {name.split(".", 1)[1] for name, _ in stiff.top_states(k, 3)} <= {"delta", "p_pu", "q_pu", "phi.d"}
    soft = operating_point_modes(build_model(synthetic(40, 4, seed=1, feeder_x_pu=0.05)))
    assert soft.stable() and soft.max_real_part < -1.0


def test_the_sparse_eigenvectors_give_the_participation_of_the_dense_ones(hierarchical, monkeypatch):
    """Above DENSE_VECTORS_MAX_STATES a mode's vectors come from inverse iteration on the
    sparse pencil: on the 12-bus model, forced, the same participation as LAPACK's vectors."""
    from mgflow.dynamics import modes as modes_module

    x, z = initial_point(hierarchical, "pf")
    dense = modes_at(hierarchical, x, z, hierarchical.p_nominal)
    monkeypatch.setattr(modes_module, "DENSE_VECTORS_MAX_STATES", 0)
    sparse = modes_at(hierarchical, x, z, hierarchical.p_nominal)
    assert np.array_equal(dense.eigenvalues, sparse.eigenvalues)
    for mode in dense.dominant(8):
        assert np.max(np.abs(sparse.participation_of(mode) - dense.participation_of(mode))) <= 1e-8


def test_a_branch_of_negative_reactance_is_named_not_divided_by_its_zero_resistance():
    """MATPOWER's case300 has a series capacitor (BR179, r 0, x -0.3697 p.u.): the model has
    no element for it, and carried as a resistive branch it made infinities and a traceback."""
    case = make_case(
        buses=[{"id": "B0"}, {"id": "B1"}],
        lines=[{"id": "C", "from": "B0", "to": "B1", "r_pu": 0.0, "x_pu": -0.1}],
        loads=[{"id": "D", "bus": "B1", "p_kw": 1.0}],
        sources=[{"id": "G", "bus": "B0", "kind": "slack"}],
    )
    with pytest.raises(mgflow.CaseError, match=r"negative reactance") as error:
        build_model(case)
    assert error.value.table == "lines" and error.value.row == "C"
