"""A bus shunt's susceptance follows its sign: a capacitor's B = w b (b > 0), a reactor's
B = b / w (b < 0, a fixed inductance), in the scan, in the droop islands' Newton power
flow (off f*) and in its Jacobian."""

from __future__ import annotations

import math

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import CASES, central_jacobian, rl_shunt_case
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.cli import main
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.operating_point import power_flow_point
from mgflow.errors import CaseError
from mgflow.kinds import shunt
from mgflow.network import Admittance, compile_network
from mgflow.pf.formulation import Formulation
from mgflow.scan.run import scan

R_OHM, L_MH, V_KV, F_HZ = 0.5, 2.0, 0.4, 50.0


def _feeder(bs_kvar: float) -> mgflow.Case:
    return rl_shunt_case(R_OHM, L_MH, bs_kvar, V_KV, F_HZ)


@pytest.mark.parametrize("q_kvar", [-40.0, -3.0, 25.0])
def test_the_scanned_shunt_is_an_inductance_or_a_capacitance_by_its_sign(q_kvar: float) -> None:
    """Z at B1 = (R + j w L_line) || Z_shunt, the shunt an inductance L = V^2 / (omega* |Q|)
    (1 / (j w L)) where it absorbs vars, a capacitance C = Q / (V^2 omega*) (j w C) where
    it supplies them, at every frequency of the scan up to the 50th harmonic."""
    result = scan(_feeder(q_kvar), buses=("B1",), f_min_hz=F_HZ, f_max_hz=50 * F_HZ, points=60)
    w = 2 * math.pi * result.f_hz
    omega_nom = 2 * math.pi * F_HZ
    v2 = (V_KV * 1e3) ** 2
    if q_kvar < 0:
        y_shunt = 1 / (1j * w * v2 / (omega_nom * -q_kvar * 1e3))
    else:
        y_shunt = 1j * w * q_kvar * 1e3 / (v2 * omega_nom)
    y_line = 1 / (R_OHM + 1j * w * L_MH * 1e-3)
    np.testing.assert_allclose(result.z_ohm[:, 0], 1 / (y_line + y_shunt), rtol=1e-10)


@settings(max_examples=60, deadline=None)
@given(
    b=st.floats(-50.0, 50.0).filter(lambda b: abs(b) > 1e-3),
    w=st.floats(0.05, 60.0),
)
def test_the_shunt_law_is_w_b_or_b_over_w_and_its_derivative_the_finite_difference(b: float, w: float) -> None:
    g, im = shunt.admittance(0.2, b, w)
    assert g == 0.2
    assert im == pytest.approx(w * b if b > 0 else b / w, rel=1e-15)
    h = 1e-6 * w
    numeric = (shunt.admittance(0.2, b, w + h)[1] - shunt.admittance(0.2, b, w - h)[1]) / (2 * h)
    assert shunt.admittance_derivative(b, w)[1] == pytest.approx(numeric, rel=1e-7)


def _droop_island_with_a_reactor() -> mgflow.Case:
    data = mgflow.load_case(CASES / "lab_3dg.yaml").to_dict()
    data["buses"][1]["bs_kvar"] = -0.8  # a reactor at a bus of a droop island, whose nu is not 1
    return mgflow.Case.from_dict(data)


def test_the_admittance_derivative_is_the_finite_difference_with_a_reactor() -> None:
    adm = Admittance(compile_network(_droop_island_with_a_reactor()))
    nu, h = 0.993, 1e-6
    analytic = adm.derivative_at(nu).toarray()
    numeric = (adm.at(nu + h).toarray() - adm.at(nu - h).toarray()) / (2 * h)
    np.testing.assert_allclose(analytic, numeric, rtol=0, atol=1e-7 * np.abs(analytic).max())


def test_the_droop_islands_jacobian_is_the_finite_difference_with_a_reactor() -> None:
    form = Formulation(compile_network(_droop_island_with_a_reactor()))
    state = form.initial_state()
    rng = np.random.default_rng(11)
    state.theta_rad = state.theta_rad + rng.normal(0, 0.05, state.theta_rad.shape)
    state.vm_pu = state.vm_pu * (1 + rng.normal(0, 0.03, state.vm_pu.shape))
    state.nu = 0.991
    x = form.pack(state)
    analytic = form.jacobian(state).toarray()
    numeric = central_jacobian(form, state, x)
    assert np.max(np.abs(analytic - numeric)) / max(1.0, np.abs(analytic).max()) < 1e-7


def test_the_reactor_of_a_droop_island_draws_v2_b_over_nu() -> None:
    """At the island's solved frequency the reactor's vars are |V|^2 |b| / nu: the power
    balance with it replaced by the constant-power load that draws exactly that (an
    independent route: no frequency law of the shunt at all) gives the same point."""
    case = _droop_island_with_a_reactor()
    solved = mgflow.solve(case).single_state()
    node = compile_network(case).node_ids.index(case.buses[1]["id"])
    v2, b_pu = solved.vm_pu[node] ** 2, -0.8 / case.to_dict()["base"]["s_kva"]
    q_kvar = v2 * -b_pu / solved.nu * case.to_dict()["base"]["s_kva"]
    data = case.to_dict()
    del data["buses"][1]["bs_kvar"]
    data["loads"].append({"id": "REACTOR", "bus": case.buses[1]["id"], "p_kw": 0.0, "q_kvar": q_kvar})
    again = mgflow.solve(mgflow.Case.from_dict(data)).single_state()
    assert again.nu == pytest.approx(solved.nu, abs=1e-10)
    np.testing.assert_allclose(again.vm_pu, solved.vm_pu, atol=1e-9)


def test_pss_refuses_a_reactor_it_cannot_carry_naming_it() -> None:
    """The stationary frame (w = 0) has no admittance for an inductance: refused, exit 2,
    not dropped as it was."""
    data = mgflow.load_case(CASES / "pss_3dg.yaml").to_dict()
    data["buses"][0]["bs_kvar"] = -1.0
    with pytest.raises(CaseError) as error:
        mgflow.pss(mgflow.Case.from_dict(data))
    assert error.value.key == "bs_kvar" and "reactor" in str(error.value)


def test_pss_refuses_a_reactor_with_exit_2(tmp_path) -> None:
    text = (CASES / "pss_3dg.yaml").read_text().replace("  - {id: B1}", "  - {id: B1, bs_kvar: -1.0}")
    path = tmp_path / "reactor.yaml"
    path.write_text(text)
    result = CliRunner().invoke(main, ["pss", str(path)])
    assert result.exit_code == 2 and "bs_kvar" in result.output


def test_the_time_domain_model_keeps_the_power_flow_with_a_reactor_off_f_star() -> None:
    """The synchronous-frame model carries the reactor by the same law (b / nu at the
    island's nu): the power flow's point is its equilibrium."""
    case = _droop_island_with_a_reactor()
    model = build_model(case)
    x, z = power_flow_point(model, mgflow.solve(case))
    f, g = model.derivatives(x, z, model.p_nominal)
    assert np.max(np.abs(f)) < 1e-10 and np.max(np.abs(g), initial=0.0) < 1e-10
