"""The registry of element kinds (mgflow.kinds), and the constant-current load it adds, one
truth per face: the written derivative against central differences of the law, the power
flow against a closed form and against a second implementation (the exponential load with
alpha = beta = 1), the EOPF against the power flow at its settings, the time domain's
equilibrium and its target, and the scan's load admittance against its closed form."""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
from conftest import CASES, make_case
from hypothesis import given, settings
from hypothesis import strategies as st
from kind_differences import central, law_differences

import mgflow
from mgflow import kinds
from mgflow.case import schema
from mgflow.errors import CaseError
from mgflow.network import compile_network

# (|V|, nu, p, q) and the power load's (alpha, beta, kpf, kqf) where the laws are smooth.
_STATE = st.tuples(st.floats(0.7, 1.3), st.floats(0.95, 1.05), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))
_EXPONENTS = st.tuples(st.floats(0.0, 3.0), st.floats(0.0, 6.0), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))


@pytest.mark.parametrize("name", list(kinds.LOAD_KINDS))
@settings(max_examples=60, deadline=None)
@given(state=_STATE, exponents=_EXPONENTS)
def test_each_load_kinds_written_derivative_is_the_central_difference_of_its_law(name, state, exponents):
    kind = kinds.LOAD_KINDS[name]
    v, nu, p, q = state
    par = exponents[: len(kind.parameters)]
    written = kind.derivative(v, nu, p, q, *par)
    by_difference = law_differences(kind, v, nu, p, q, par)
    np.testing.assert_allclose(np.asarray(written, dtype=float), by_difference, rtol=1e-6, atol=1e-7)


def test_the_schema_takes_the_load_keys_from_the_kinds_once_each():
    loads = schema.table("loads")
    names = [key.name for key in loads.keys]
    assert len(names) == len(set(names))
    for kind in kinds.LOAD_KINDS.values():
        for key in kind.keys:
            assert loads.sub(key.name) == key
    assert loads.child("model").choices == (*kinds.LOAD_KINDS, kinds.IMPEDANCE_LOAD)


def _models(case: mgflow.Case, **values: object) -> mgflow.Case:
    """The case with every power load's row updated by ``values``, the exponential keys at
    their defaults unless given."""
    data = case.to_dict()
    for load in data["loads"]:
        if kinds.load_model(load) == kinds.DEFAULT_LOAD:
            load.update({"alpha": 0.0, "beta": 0.0, "kpf": 0.0, "kqf": 0.0, **values})
    return mgflow.Case.from_dict(data)


def _two_bus(p_kw: float, q_kvar: float, r_ohm: float, x_ohm: float) -> mgflow.Case:
    return make_case(
        buses=[{"id": "B0"}, {"id": "B1"}],
        lines=[{"id": "L1", "from": "B0", "to": "B1", "r_ohm": r_ohm, "x_ohm": x_ohm}],
        sources=[{"id": "GRID", "bus": "B0", "kind": "slack", "v_pu": 1.0}],
        loads=[{"id": "I1", "bus": "B1", "model": "current", "p_kw": p_kw, "q_kvar": q_kvar}],
    )


@pytest.mark.parametrize(("p_kw", "q_kvar", "r_ohm", "x_ohm"), [(5.0, 3.0, 0.5, 0.3), (8.0, -2.0, 0.2, 0.6)])
def test_a_current_load_behind_a_line_is_the_closed_form_of_its_quadratic(p_kw, q_kvar, r_ohm, x_ohm):
    """I = (p - jq) e^{j theta1} has a fixed magnitude, so V1 = 1 - Z I gives
    e^{j theta1} (|V1| + w) = 1 with w = Z (p - jq): |V1| = -Re w + sqrt(1 - (Im w)^2),
    theta1 = -arg(|V1| + w) (10 kVA, 400 V base: Z in p.u. = Z_ohm / 16)."""
    result = mgflow.solve(_two_bus(p_kw, q_kvar, r_ohm, x_ohm))
    w = complex(r_ohm, x_ohm) / 16.0 * complex(p_kw, -q_kvar) / 10.0
    v1 = -w.real + math.sqrt(1.0 - w.imag**2)
    theta1 = -cmath.phase(v1 + w)
    bus = result.buses["B1"]
    assert bus["v_pu"] == pytest.approx(v1, abs=1e-12)
    assert math.radians(bus["angle_deg"]) == pytest.approx(theta1, abs=1e-12)
    load = result.loads["I1"]
    assert load["p_kw"] == pytest.approx(p_kw * v1, rel=1e-12)
    assert load["q_kvar"] == pytest.approx(q_kvar * v1, rel=1e-12)


@pytest.mark.parametrize("name", ["hierarchical_12bus.yaml", "droop_12bus.yaml", "lab_3dg.yaml"])
def test_current_loads_solve_as_exponential_loads_with_unit_exponents(name):
    case = mgflow.load_case(CASES / name)
    current = mgflow.solve(_models(case, model="current"))
    exponential = mgflow.solve(_models(case, alpha=1.0, beta=1.0))
    constant_power = mgflow.solve(_models(case))
    for table in ("buses", "dgs", "loads"):
        ours, twin = current.solution[table].columns, exponential.solution[table].columns
        assert ours.keys() == twin.keys()
        for key, values in twin.items():
            if np.asarray(values).dtype.kind == "f":
                np.testing.assert_allclose(ours[key], values, rtol=1e-12, atol=1e-12, err_msg=f"{table}.{key}")
    # and it is another case than the constant-power one (the test can fail)
    v, v_power = current.buses.column("v_pu"), constant_power.buses.column("v_pu")
    assert np.max(np.abs(np.asarray(v) - np.asarray(v_power))) > 1e-6


def test_the_eopf_optimum_with_a_current_load_is_the_power_flow_at_its_settings():
    pytest.importorskip("casadi")
    from mgflow.opf.optimize import optimize

    case = _models(mgflow.load_case(CASES / "lab_3dg.yaml"), model="current")
    result = optimize(case)
    assert result.optimal, result.message
    pf = mgflow.solve(case.with_values(result.settings()))
    for bus_id in pf.buses.ids:
        bus = pf.buses[bus_id]
        assert result.buses[bus_id]["v_pu"] == pytest.approx(bus["v_pu"], abs=1e-8)
        assert result.buses[bus_id]["angle_deg"] == pytest.approx(bus["angle_deg"], abs=1e-6)
    for dg_id in pf.dgs.ids:
        assert result.dgs[dg_id]["p_kw"] == pytest.approx(pf.dgs[dg_id]["p_kw"], abs=1e-6)


def test_the_time_domain_equilibrium_with_current_loads_is_the_power_flow():
    pytest.importorskip("casadi")
    from mgflow.dynamics.builder import build_model
    from mgflow.dynamics.simulate import initial_point

    model = build_model(_models(mgflow.load_case(CASES / "hierarchical_12bus.yaml"), model="current"))
    x, z = initial_point(model, "pf")
    f, g = model.derivatives(x, z, model.p_nominal)
    assert np.max(np.abs(f)) <= 1e-8
    assert np.max(np.abs(g)) <= 1e-10


@pytest.mark.parametrize("v_step", [0.9, 1.0, 1.1])
def test_the_time_domain_target_of_a_current_load_draws_the_same_current_after_a_voltage_step(v_step):
    """The stamp's admittance settles at the target; at |V| = v_step the current it then
    draws, |y| |V|, is |S| at 1 p.u., whatever the step, in numbers and as CasADi builds it."""
    ca = pytest.importorskip("casadi")
    kind = kinds.LOAD_KINDS["current"]
    p, q = 0.5, 0.3
    g, b = kind.admittance(v_step, v_step * v_step, 1.0, p, q)
    assert math.hypot(g, b) * v_step == pytest.approx(math.hypot(p, q), rel=1e-14)
    v = ca.SX.sym("v")
    g_sx, b_sx = kind.admittance(v, v * v, 1.0, p, q)
    magnitude = ca.Function("i", [v], [ca.sqrt(g_sx**2 + b_sx**2) * v])
    assert float(magnitude(v_step)) == pytest.approx(math.hypot(p, q), rel=1e-14)


def test_the_scan_carries_a_current_load_as_the_admittance_drawing_its_power_at_the_operating_point():
    """y = conj(S(|V|)) / |V|^2 = (p - jq) / |V| at the power flow's |V|; the exponential
    twin gives the same element, and the constant-power load another."""
    from mgflow.scan.network import scan_network

    base = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    case = _models(base, model="current")
    sn = scan_network(case)
    pl = sn.net.power_loads
    v = np.array([sn.power_flow.buses[sn.net.node_ids[k]]["v_pu"] for k in pl.node])
    np.testing.assert_allclose(sn.load_y_pu, (pl.p_pu - 1j * pl.q_pu) / v, rtol=1e-12)
    twin = scan_network(_models(base, alpha=1.0, beta=1.0))
    np.testing.assert_allclose(twin.load_y_pu, sn.load_y_pu, rtol=1e-12)
    assert np.max(np.abs(scan_network(base).load_y_pu - sn.load_y_pu)) > 1e-4


def test_a_mixed_table_keeps_each_kind_in_its_group_and_reports_in_case_order():
    case = make_case(
        buses=[{"id": "B0"}, {"id": "B1"}],
        lines=[{"id": "L1", "from": "B0", "to": "B1", "r_ohm": 0.5, "x_ohm": 0.3}],
        sources=[{"id": "GRID", "bus": "B0", "kind": "slack"}],
        loads=[
            {"id": "I1", "bus": "B1", "model": "current", "p_kw": 2.0, "q_kvar": 1.0},
            {"id": "P1", "bus": "B1", "p_kw": 3.0, "q_kvar": 1.0},
            {"id": "Z1", "bus": "B1", "r_ohm": 40.0},
        ],
    )
    pl = compile_network(case).power_loads
    assert pl.groups == (("power", 0, 1), ("current", 1, 2))
    assert pl.ids == ("P1", "I1")
    result = mgflow.solve(case)
    assert result.loads.ids == ["I1", "P1", "Z1"]
    v = result.buses["B1"]["v_pu"]
    assert result.loads["I1"]["p_kw"] == pytest.approx(2.0 * v, rel=1e-12)
    assert result.loads["P1"]["p_kw"] == pytest.approx(3.0, rel=1e-12)
    assert result.loads["Z1"]["p_kw"] == pytest.approx(v**2 * 400.0**2 / 40.0 / 1e3, rel=1e-12)


@pytest.mark.parametrize(
    ("load", "key"),
    [
        ({"model": "current", "p_kw": 1.0, "alpha": 2.0}, "alpha"),
        ({"model": "current", "p_kw": 1.0, "kqf": 1.0}, "kqf"),
        ({"model": "current", "r_ohm": 10.0}, "p_kw"),
        ({"model": "power", "r_ohm": 10.0}, "p_kw"),
        ({"model": "impedance", "p_kw": 1.0}, "p_kw"),
        ({"model": "current", "p_kw": 1.0, "r_ohm": 10.0}, "r_ohm"),
        ({"model": "constant", "p_kw": 1.0}, "model"),
    ],
)
def test_a_load_whose_model_and_keys_disagree_is_refused_by_key(load, key):
    with pytest.raises(CaseError) as error:
        make_case(
            buses=[{"id": "B0"}, {"id": "B1"}],
            lines=[{"id": "L1", "from": "B0", "to": "B1", "r_ohm": 0.5, "x_ohm": 0.3}],
            sources=[{"id": "GRID", "bus": "B0", "kind": "slack"}],
            loads=[{"id": "X1", "bus": "B1", **load}],
        )
    assert f"'{key}'" in str(error.value) or key in {e.key for e in getattr(error.value, "errors", [error.value])}


@pytest.mark.parametrize("name", list(kinds.UNIT_KINDS))
@settings(max_examples=40, deadline=None)
@given(x=st.floats(-0.5, 1.5), ref=st.floats(-0.5, 1.5), p_set=st.floats(-1.0, 1.0), gain=st.floats(0.0, 50.0))
def test_each_unit_kinds_written_derivative_is_the_central_difference_of_its_p_law(name, x, ref, p_set, gain):
    kind = kinds.UNIT_KINDS[name]
    written = kind.p_derivative(x, ref, p_set, gain)
    assert written == pytest.approx(central(lambda y: kind.p_law(y, ref, p_set, gain), x, 1e-6), rel=1e-6, abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(v=st.floats(0.8, 1.2), u=st.floats(-0.1, 0.1), g_q=st.floats(0.0, 50.0))
def test_the_units_q_law_has_its_written_derivative(v, u, g_q):
    from mgflow.kinds.unit_base import q_derivative, q_law

    dq_dv, dq_du = q_derivative(g_q)
    assert dq_dv == pytest.approx(central(lambda y: q_law(y, 1.0, u, 0.1, g_q), v, 1e-6), rel=1e-6, abs=1e-6)
    assert dq_du == pytest.approx(central(lambda y: q_law(v, 1.0, y, 0.1, g_q), u, 1e-6), rel=1e-6, abs=1e-6)


def test_the_schema_takes_the_unit_controls_from_the_registry():
    control = schema.table("dgs").child("control")
    assert control.choices == tuple(kinds.UNIT_KINDS)
    assert sorted(kind.code for kind in kinds.UNIT_KINDS.values()) == list(range(len(kinds.UNIT_KINDS)))


def test_the_sources_fixed_injections_follow_their_kinds():
    """A pq source injects P + jQ, a pv source P (its Q an outcome), a slack nothing fixed."""
    from mgflow.pf.formulation import Formulation

    case = make_case(
        buses=[{"id": "B0"}, {"id": "B1"}, {"id": "B2"}],
        lines=[
            {"id": "L1", "from": "B0", "to": "B1", "r_ohm": 0.5, "x_ohm": 0.3},
            {"id": "L2", "from": "B1", "to": "B2", "r_ohm": 0.5, "x_ohm": 0.3},
        ],
        sources=[
            {"id": "GRID", "bus": "B0", "kind": "slack"},
            {"id": "G1", "bus": "B1", "kind": "pv", "p_kw": 2.0, "v_pu": 1.01},
            {"id": "S2", "bus": "B2", "kind": "pq", "p_kw": 1.0, "q_kvar": -0.5},
        ],
        loads=[{"id": "P2", "bus": "B2", "p_kw": 4.0, "q_kvar": 1.0}],
    )
    form = Formulation(compile_network(case))
    np.testing.assert_array_equal(form.fixed_injection_pu, [0.0, 0.2, 0.1 - 0.05j])
    roles = form.net.roles
    assert roles.slack.tolist() == [True, False, False]
    assert roles.fixed_v.tolist() == [True, True, False]
    assert form.net.frequency_fixed
    result = mgflow.solve(case)
    assert result.buses["B1"]["v_pu"] == pytest.approx(1.01, abs=1e-12)
    assert result.sources["S2"]["q_kvar"] == pytest.approx(-0.5, abs=1e-12)
