"""Several energised islands in one case, and where Newton starts (file, flat, dc)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import make_case
from test_cli import invoke

import mgflow
from mgflow.errors import CaseError
from mgflow.network import compile_network
from mgflow.pf.formulation import Formulation
from mgflow.pf.start import dc_state, start_state

V_BASE_V, W0 = 400.0, 2 * math.pi * 50


def _island(tag, r_load, kp):
    return {
        "buses": [{"id": f"A{tag}"}, {"id": f"B{tag}"}],
        "lines": [{"id": f"L{tag}", "from": f"A{tag}", "to": f"B{tag}", "r_ohm": 0.5}],
        "loads": [{"id": f"R{tag}", "bus": f"B{tag}", "r_ohm": r_load}],
        "dgs": [{"id": f"G{tag}", "bus": f"A{tag}", "control": "droop", "kp": kp, "kq": 1e-3, "v_set_pu": 1.0}],
    }


def _two_droop_islands():
    one, two = _island("1", 20.0, 2e-5), _island("2", 40.0, 1e-5)
    return make_case(**{table: one[table] + two[table] for table in one})


def test_each_droop_island_runs_at_its_own_frequency():
    result = mgflow.solve(_two_droop_islands(), tol=1e-12)
    assert len(result.islands) == 2
    for island, (r_load, kp) in zip(result.islands, ((20.0, 2e-5), (40.0, 1e-5)), strict=True):
        # a resistive island: Q = 0, |V| = V*, P = V*^2 / R, omega = omega* - kp P
        p_w = V_BASE_V**2 / (0.5 + r_load)
        assert island["frequency_hz"] == pytest.approx((W0 - kp * p_w) / (2 * math.pi), abs=1e-9)
        assert island["generation_kw"] == pytest.approx(p_w / 1e3, abs=1e-9)
    assert math.isnan(result.frequency_hz)  # no one frequency for the case
    assert [b["id"] for b in result.buses] == ["A1", "B1", "A2", "B2"]  # the case's order
    assert result.dgs["G2"]["p_kw"] == pytest.approx(V_BASE_V**2 / 40.5 / 1e3, abs=1e-9)


def test_islands_are_reported_by_the_command(tmp_path):
    import yaml

    path = tmp_path / "two.yaml"
    path.write_text(yaml.safe_dump(_two_droop_islands().to_dict()))
    solved = invoke("solve", path)
    assert solved.exit_code == 0 and "2 islands, each solved as its own synchronous network" in solved.output
    refused = invoke("opf", path)
    assert refused.exit_code == 2 and "islands" in refused.output and "mgflow solve" in refused.output


def test_hierarchical_units_cut_off_from_their_secondary_control_are_refused():
    data = _two_droop_islands().to_dict()
    data["dgs"][1]["control"] = "hierarchical"
    data["secondary"] = {"frequency": {"bus": "A1", "kp": 0.02, "ki": 4.0}}
    data["dgs"][0]["control"] = "hierarchical"
    with pytest.raises(CaseError, match="in another island"):
        mgflow.solve(mgflow.Case.from_dict(data))


def _two_bus(**line):
    return make_case(
        buses=[{"id": "A"}, {"id": "B", "v_start_pu": 0.97, "angle_start_deg": -3.0}],
        lines=[{"id": "L", "from": "A", "to": "B", "r_pu": 0.0, "x_pu": 0.1, **line}],
        loads=[{"id": "P", "bus": "B", "p_kw": 1.0, "q_kvar": 0.0}],
        sources=[{"id": "S", "bus": "A", "kind": "slack", "v_pu": 1.0}],
    )


@pytest.mark.parametrize("shift_deg", [0.0, 5.0])
def test_dc_angles_are_the_dc_power_flow(shift_deg):
    # B' theta = P: theta_B = -P x - shift (1 kW on 10 kVA is 0.1 p.u.)
    form = Formulation(compile_network(_two_bus(shift_deg=shift_deg)))
    theta = dc_state(form).theta_rad
    assert theta[1] == pytest.approx(-0.1 * 0.1 - math.radians(shift_deg), abs=1e-14)


def test_file_start_takes_the_case_values_and_flat_ignores_them():
    form = Formulation(compile_network(_two_bus()))
    file = start_state(form, "file")
    assert file.vm_pu[1] == 0.97 and file.theta_rad[1] == pytest.approx(math.radians(-3.0))
    flat = start_state(form, "flat")
    assert flat.vm_pu[1] == 1.0 and flat.theta_rad[1] == 0.0
    # every start reaches the same solution of this case
    solutions = [mgflow.solve(_two_bus(), init=init, tol=1e-12).buses["B"]["v_pu"] for init in ("file", "flat", "dc")]
    assert max(solutions) - min(solutions) < 1e-12


def test_a_low_voltage_solution_is_warned():
    # From a start near the lower branch, Newton finds the low-voltage solution of the
    # two-bus equations: V^2 - V cos... has two roots; the lower one is below 0.5 p.u.
    case = make_case(
        buses=[{"id": "A"}, {"id": "B", "v_start_pu": 0.1, "angle_start_deg": -30.0}],
        lines=[{"id": "L", "from": "A", "to": "B", "r_pu": 0.0, "x_pu": 0.5}],
        loads=[{"id": "P", "bus": "B", "p_kw": 2.0, "q_kvar": 0.0}],
        sources=[{"id": "S", "bus": "A", "kind": "slack", "v_pu": 1.0}],
    )
    low = mgflow.solve(case, init="file", tol=1e-12)
    high = mgflow.solve(case, init="flat", tol=1e-12)
    # P = V sin(delta) / x with cos(delta) = V: V^2 (1 - V^2) = (P x)^2, two positive roots
    px = 0.2 * 0.5
    roots = sorted(math.sqrt((1 + s * math.sqrt(1 - 4 * px**2)) / 2) for s in (-1, 1))
    assert low.buses["B"]["v_pu"] == pytest.approx(roots[0], abs=1e-9)
    assert high.buses["B"]["v_pu"] == pytest.approx(roots[1], abs=1e-9)
    assert "low-voltage solution" in low.warnings[0]
    assert not any("low-voltage" in w for w in high.warnings)


def test_a_near_zero_impedance_converges_at_its_rounding_floor():
    case = make_case(
        buses=[{"id": "A"}, {"id": "B"}, {"id": "C"}],
        lines=[
            {"id": "L1", "from": "A", "to": "B", "r_pu": 0.01, "x_pu": 0.05},
            {"id": "L2", "from": "B", "to": "C", "r_pu": 0.0, "x_pu": 1e-13},
        ],
        loads=[{"id": "P", "bus": "C", "p_kw": 3.0, "q_kvar": 1.0}],
        sources=[{"id": "S", "bus": "A", "kind": "slack", "v_pu": 1.0}],
    )
    result = mgflow.solve(case, tol=1e-12)
    b, c = result.buses["B"], result.buses["C"]
    assert abs(b["v_pu"] - c["v_pu"]) < 1e-9  # the two buses are one node in all but name
    assert result.mismatch_history[-1] <= np.finfo(float).eps * 2 / 1e-13
    assert result.mismatch_history[-1] <= 1e-12 or "rounding floor" in " ".join(result.warnings)
    # converged says whether the tolerance was met; the status says where it stopped instead
    assert result.converged == (result.mismatch_history[-1] <= 1e-12)
    assert result.status == ("converged" if result.converged else "rounding_floor")
    from mgflow.report.text import summary

    assert ("converged in" if result.converged else "stopped at the rounding floor in") in summary(
        result, "case", case.base
    )
