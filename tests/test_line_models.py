"""The line-model table (``mgflow.kinds.line_models``) and the one admittance assembler
(``mgflow.network.Assembler``): the real-arithmetic laws against complex arithmetic written
here, every written d/dw against central differences and CasADi's AD, the table's refusals,
and the EOPF, which now takes a distributed line, against Y(nu) built here and against the
independent SLSQP optimum over the Newton power flow."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.dynamics.builder import build_model
from mgflow.errors import CaseError
from mgflow.kinds import impedance_load, line_models, shunt
from mgflow.network import Admittance, compile_network
from mgflow.opf.model import _network_injections
from mgflow.opf.optimize import optimize
from mgflow.opf.reference import optimize_slsqp
from mgflow.scan.network import admittance_at, admittance_stack, scan_network


def _complex_uniform_line(r, x, b, w):
    """(Z', Y'/2, dZ'/dw, d(Y'/2)/dw) of the telegrapher's equations by complex numpy
    arithmetic (the hyperbolic functions of theta = sqrt(z y), numpy's branch), the closed
    forms only: the truth away from theta = 0."""
    z, y = r + 1j * w * x, 1j * w * b
    u = z * y
    theta = np.sqrt(u)
    q = theta / 2
    s, t = np.sinh(theta) / theta, np.tanh(q) / q
    ds, dt = (np.cosh(theta) - s) / (2 * u), (q / np.cosh(q) ** 2 - np.tanh(q)) / (8 * q**3)
    du = 1j * (x * y + z * b)
    return z * s, 0.5 * y * t, 1j * x * s + z * ds * du, 0.5j * b * t + 0.5 * y * dt * du


def _series_truth(r, x, b, w):
    """(Z', Y'/2) near theta = 0 from the series of sinh(theta)/theta and tanh(q)/q to u^5."""
    z, y = r + 1j * w * x, 1j * w * b
    u = z * y
    s = sum(u**k / np.prod(np.arange(1, 2 * k + 2, dtype=float)) for k in range(6))
    t = 1 - u / 12 + u**2 / 120 - 17 * u**3 / 20160 + 31 * u**4 / 362880 - 691 * u**5 / 79833600
    return z * s, 0.5 * y * t


@settings(max_examples=300, deadline=None)
@given(
    r=st.floats(0.0, 2.0),
    x=st.floats(1e-3, 5.0),
    b=st.floats(1e-5, 2.0),
    w=st.floats(1e-3, 300.0),
)
def test_the_real_uniform_line_is_the_complex_one_to_round_off(r, x, b, w):
    """Either side of the series threshold, up to |theta| = 3 (short of the half-wave pole,
    where both lose digits to the pole itself)."""
    u = abs(complex(r, w * x) * 1j * w * b)
    if u > 9.0:
        return
    line = line_models.uniform_line(r, x, b, w)
    got = [complex(*pair) for pair in line]
    if u >= line_models.SERIES_THETA2:
        truth = _complex_uniform_line(r, x, b, w)
        for value, expected in zip(got, truth, strict=True):
            assert abs(value - expected) <= 1e-12 * abs(expected)
    else:
        for value, expected in zip(got[:2], _series_truth(r, x, b, w), strict=True):
            assert abs(value - expected) <= 1e-14 * abs(expected)


DATA = line_models.LineData(r_pu=0.3, x_pu=0.9, b_pu=0.4, tap_re=0.97, tap_im=0.05)


def _flat(parts):
    return np.array([value for pair in parts for value in pair], dtype=float)


@pytest.mark.parametrize("model", line_models.MODELS.values(), ids=lambda m: m.name)
@pytest.mark.parametrize("w", [0.02, 0.97, 1.0, 7.5])  # theta^2 from 1e-4 (series) to 20 (closed form)
def test_each_models_written_derivative_is_the_central_difference_and_casadis_ad(model, w):
    data = DATA._replace(b_pu=0.0) if model.code == line_models.SHORT else DATA
    h = 1e-6 * w
    quotient = (_flat(model.two_port(data, w + h)) - _flat(model.two_port(data, w - h))) / (2 * h)
    written = _flat(model.two_port_dw(data, w))
    np.testing.assert_allclose(written, quotient, rtol=1e-6, atol=1e-9)
    symbol = ca.SX.sym("w")
    law = ca.vertcat(*[value for pair in model.two_port(data, symbol) for value in pair])
    f = ca.Function("f", [symbol], [law, ca.jacobian(law, symbol)])
    value, ad = (np.array(out).ravel() for out in f(w))
    np.testing.assert_allclose(value, _flat(model.two_port(data, w)), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(ad, written, rtol=1e-10, atol=1e-13)


@settings(max_examples=100, deadline=None)
@given(r=st.floats(0.0, 5.0), x=st.floats(-5.0, 5.0), w=st.floats(0.05, 60.0))
def test_the_impedance_load_and_shunt_derivatives_are_the_central_differences(r, x, w):
    if abs(complex(r, w * x)) < 1e-3:
        return
    h = 1e-6 * w
    for law, derivative in (
        (lambda nu: impedance_load.admittance(r, x, nu), impedance_load.admittance_derivative(r, x, w)),
        (lambda nu: shunt.admittance(r, x, nu), shunt.admittance_derivative(x, w)),
    ):
        quotient = (np.array(law(w + h)) - np.array(law(w - h))) / (2 * h)
        scale = max(1.0, float(np.max(np.abs(quotient))))
        np.testing.assert_allclose(np.array(derivative, dtype=float), quotient, rtol=1e-6, atol=1e-7 * scale)


def _lab_with_a_distributed_line(c_total_uf):
    """lab_3dg with L23 a distributed line of the same series totals over 2 km."""
    data = mgflow.load_case(CASES / "lab_3dg.yaml").to_dict()
    length = 2.0
    data["lines"][1] = {
        "id": "L23",
        "from": "PCC2",
        "to": "PCC3",
        "model": "distributed",
        "length_km": length,
        "r_ohm_per_km": 0.45 / length,
        "l_mh_per_km": 1.45 / length,
        "c_uf_per_km": c_total_uf / length,
    }
    data["lines"][0]["tap_ratio"], data["lines"][0]["shift_deg"] = 0.98, 2.0
    data["buses"][1]["bs_kvar"] = -0.3  # a reactor: B = b / nu
    return mgflow.Case.from_dict(data)


def _complex_admittance(net, nu):
    """Y(nu) built entry by entry with complex arithmetic: lumped branches as the π circuit
    behind an ideal transformer, the distributed one by ``_complex_uniform_line``."""
    br, n = net.branches, net.n_node
    y = np.zeros((n, n), dtype=complex)
    for k in range(len(br.ids)):
        r, x, b, t = br.r_pu[k], br.x_pu[k], br.b_pu[k], complex(br.tap[k])
        if br.model[k] == line_models.DISTRIBUTED:
            z_s, y_half, _, _ = _complex_uniform_line(r, x, b, nu)
        else:
            z_s, y_half = r + 1j * nu * x, 0.5j * nu * b
        y_s = 1 / z_s
        f, to = br.f[k], br.t[k]
        y[f, f] += (y_s + y_half) / abs(t) ** 2
        y[f, to] -= y_s / np.conj(t)
        y[to, f] -= y_s / t
        y[to, to] += y_s + y_half
    b_node = net.b_shunt_pu
    y[np.arange(n), np.arange(n)] += net.g_shunt_pu + 1j * np.where(b_node > 0, nu * b_node, b_node / nu)
    il = net.impedance_loads
    for node, r, x in zip(il.node, il.r_pu, il.x_pu, strict=True):
        y[node, node] += 1 / (r + 1j * nu * x)
    return y


@pytest.mark.parametrize("c_total_uf", [0.3, 40.0])  # theta^2 at f*: 4e-5 (series), 5e-3 (closed form)
def test_the_eopf_network_and_the_power_flows_admittance_are_y_built_here(c_total_uf):
    net = compile_network(_lab_with_a_distributed_line(c_total_uf))
    rng = np.random.default_rng(7)
    vm_s, th_s, nu_s = ca.SX.sym("vm", net.n_node), ca.SX.sym("th", net.n_node), ca.SX.sym("nu")
    injections = ca.Function("s", [vm_s, th_s, nu_s], [*_network_injections(net, vm_s, th_s, nu_s)])
    admittance = Admittance(net)
    for nu in (0.985, 1.0, 1.02):
        vm, theta = rng.uniform(0.9, 1.1, net.n_node), rng.uniform(-0.2, 0.2, net.n_node)
        v = vm * np.exp(1j * theta)
        y = _complex_admittance(net, nu)
        s = v * np.conj(y @ v)
        p, q = (np.array(out).ravel() for out in injections(vm, theta, nu))
        np.testing.assert_allclose(p + 1j * q, s, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(admittance.at(nu).toarray(), y, rtol=1e-12, atol=1e-12)
        h = 1e-6
        quotient = (_complex_admittance(net, nu + h) - _complex_admittance(net, nu - h)) / (2 * h)
        np.testing.assert_allclose(admittance.derivative_at(nu).toarray(), quotient, rtol=1e-6, atol=1e-8)


def test_the_eopf_takes_a_distributed_line_and_finds_the_newton_power_flows_optimum():
    """The EOPF's optimum (its network by the table's laws in CasADi) is rechecked by the
    Newton power flow, and an independent optimiser (SLSQP over the Newton power flow) finds
    the same objective."""
    case = _lab_with_a_distributed_line(40.0)
    eopf = optimize(case, stability_check=False)
    assert eopf.optimal and eopf.check["passed"], eopf.check
    assert eopf.check["max_error"]["v_pu"] < 1e-6
    reference = optimize_slsqp(case)
    assert reference.success, reference.message
    assert reference.objective == pytest.approx(eopf.objective, rel=1e-5)
    # Its stability check needs the time-domain model, which refuses the line: said, not skipped silently.
    checked = optimize(case)
    assert checked.stability is not None and checked.stability["checked"] is False
    assert "L23" in checked.stability["message"]
    assert any("not checked" in note and "L23" in note for note in checked.warnings), checked.warnings


def test_the_scans_dense_and_sparse_assemblies_are_one_matrix():
    sn = scan_network(_lab_with_a_distributed_line(40.0))
    for nu in (0.5, 1.0, 37.0):
        dense = admittance_stack(sn, np.array([nu]))[0]
        np.testing.assert_allclose(admittance_at(sn, nu).toarray(), dense, rtol=1e-14, atol=1e-14)


def test_the_time_domain_models_refuse_a_distributed_line_by_the_table():
    case = _lab_with_a_distributed_line(40.0)
    for stationary, study in ((False, line_models.TIME_DOMAIN), (True, line_models.PSS)):
        assert study not in line_models.MODELS[line_models.DISTRIBUTED].studies
        with pytest.raises(CaseError, match=study.replace("(", r"\(").replace(")", r"\)")) as info:
            build_model(case, stationary=stationary)
        assert (info.value.table, info.value.row, info.value.key) == ("lines", "L23", "model")
    net = compile_network(case)
    assert net.branches.model.tolist() == [line_models.SHORT, line_models.DISTRIBUTED] + [line_models.PI] * (
        len(net.branches.ids) - 2
    )
