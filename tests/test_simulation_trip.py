"""What simulate reports around a trip: the tripped unit's own node has no voltage, the step
of a bus voltage at the trip is a resolved transient of the model (not of the output grid),
and a unit above its rating at the end is warned as ``solve`` warns."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from conftest import CASES

import mgflow
from mgflow.cli import main
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.events import Event
from mgflow.dynamics.simulate import simulate, simulation_notes

TRIP = [Event(0.5, "disconnect", "DG5")]


@pytest.fixture(scope="module")
def hierarchical():
    return build_model(mgflow.load_case(CASES / "hierarchical_12bus.yaml"))


def test_the_tripped_units_own_node_has_no_voltage_after_the_trip(hierarchical) -> None:
    run = simulate(hierarchical, 0.6, events=TRIP, dt_out_s=1e-2)
    table = run.table()
    after = np.flatnonzero(np.isclose(table["time_s"], 0.5))[1]  # the row after the event
    assert np.all(np.isfinite(table["DG5.c.v_pu"][:after]))
    assert np.all(np.isnan(table["DG5.c.v_pu"][after:])) and np.all(np.isnan(table["DG5.c.angle_deg"][after:]))
    assert np.all(np.isfinite(table["DG4.c.v_pu"])) and np.all(np.isfinite(table["B9.v_pu"]))
    units = run.units()
    assert units["DG5"]["connected"] is False and units["DG4"]["connected"] is True
    assert run.to_dict()["units"]["DG5"]["connected"] is False


def test_the_step_at_the_trip_is_the_models_transient_not_the_output_grids(hierarchical) -> None:
    coarse = simulate(hierarchical, 0.502, events=TRIP, dt_out_s=1e-3).table()
    fine = simulate(hierarchical, 0.502, events=TRIP, dt_out_s=1e-5).table()
    for table in (coarse, fine):
        k = np.flatnonzero(np.isclose(table["time_s"], 0.5))
        assert table["B9.v_pu"][k[0]] == pytest.approx(1.02, abs=1e-9)  # held by the restoration
        assert table["B9.v_pu"][k[1]] < 0.75  # the step, at once
    # the same step and the same recovery, whatever the output step
    at = lambda table, t: float(np.interp(t, table["time_s"][1:], table["B9.v_pu"][1:]))  # noqa: E731
    fine_k = np.flatnonzero(np.isclose(fine["time_s"], 0.5))[1]
    coarse_k = np.flatnonzero(np.isclose(coarse["time_s"], 0.5))[1]
    assert coarse["B9.v_pu"][coarse_k] == pytest.approx(fine["B9.v_pu"][fine_k], abs=1e-9)
    assert at(coarse, 0.501) == pytest.approx(at(fine, 0.501), abs=1e-6)
    # resolved: a smooth rise, back within 5 % of the nominal voltage in 0.1 ms
    rise = fine["B9.v_pu"][fine_k : fine_k + 11]
    assert np.all(np.diff(rise) > 0.0) and rise[-1] > 0.95 * 1.02
    notes = simulation_notes(hierarchical, TRIP, 1.0, "pf")
    assert any(note.startswith("B9 has no capacitance: at DG5's trip") for note in notes)


def test_a_unit_above_its_rating_at_the_end_is_warned_as_solve_warns(tmp_path) -> None:
    data: dict[str, Any] = yaml.safe_load((CASES / "lab_3dg.yaml").read_text())
    for dg in data["dgs"]:
        dg["s_max_kva"] = 0.8
    case = mgflow.Case.from_dict(data)
    expected = [w for w in mgflow.solve(case).warnings if w.startswith("unit ")]
    assert len(expected) == 3  # the power flow's own check: each unit carries about 1 kVA
    run = simulate(case, 0.05, dt_out_s=1e-2)  # from the power flow, an equilibrium
    assert run.warnings() == [f"at the end, {w}" for w in expected]
    # the truth of the time domain: the final P, Q against the case's s_max_kva
    final = run.units()
    assert all(math.hypot(final[i]["p_kw"], final[i]["q_kvar"]) > 0.8 for i in ("DG1", "DG2", "DG3"))
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(data))
    out = CliRunner().invoke(main, ["simulate", str(path), "--t-end", "0.05"])
    assert out.exit_code == 0
    assert f"warning: at the end, {expected[0]}" in out.stderr


def test_a_run_settled_after_the_trip_warns_as_the_power_flow_without_the_unit_does(hierarchical) -> None:
    # At 1 s the transient is not over: the warned units are those over their s_max_kva then.
    early = simulate(hierarchical, 1.0, events=TRIP, dt_out_s=0.1)
    final = early.units()
    s_max = {dg["id"]: dg["s_max_kva"] for dg in hierarchical.net.case.dgs}
    over = [i for i in s_max if final[i]["connected"] and math.hypot(final[i]["p_kw"], final[i]["q_kvar"]) > s_max[i]]
    assert over and [w.split(":")[0] for w in early.warnings()] == [f"at the end, unit {i}" for i in over]
    settled = simulate(hierarchical, 15.0, events=TRIP, dt_out_s=0.1)
    assert settled.warnings() == [f"at the end, {w}" for w in _warnings_without_dg5() if w.startswith("unit ")]


def _warnings_without_dg5() -> list[str]:
    data = mgflow.load_case(CASES / "hierarchical_12bus.yaml").to_dict()
    data["dgs"] = [dg for dg in data["dgs"] if dg["id"] != "DG5"]
    for controller in data["secondary"]["voltage"]:
        controller["dgs"] = [dg for dg in controller["dgs"] if dg != "DG5"]
    return list(mgflow.solve(mgflow.Case.from_dict(data, str(CASES / "hierarchical_12bus.yaml"))).warnings)
