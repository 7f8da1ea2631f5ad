"""Small cases whose solution is known by hand, one per control mode and load model."""

from __future__ import annotations

import math

import pytest
from conftest import make_case
from scipy.optimize import brentq

import mgflow

S_BASE_VA, V_BASE_V, W0 = 10e3, 400.0, 2 * math.pi * 50
Z_BASE = V_BASE_V**2 / S_BASE_VA  # 16 ohm


def test_droop_unit_feeding_a_resistor_through_a_resistive_line():
    # No reactance anywhere: Q = 0, so |V| = V* exactly, and P = V*^2 / R_total (volts, ohm).
    r_line, r_load, kp, v_set = 0.5, 20.0, 2e-5, 1.02
    case = make_case(
        buses=[{"id": "A"}, {"id": "B"}],
        lines=[{"id": "L", "from": "A", "to": "B", "r_ohm": r_line}],
        loads=[{"id": "R", "bus": "B", "r_ohm": r_load}],
        dgs=[{"id": "G", "bus": "A", "control": "droop", "kp": kp, "kq": 1e-3, "v_set_pu": v_set}],
    )
    result = mgflow.solve(case, tol=1e-12)
    p_w = (v_set * V_BASE_V) ** 2 / (r_line + r_load)
    assert result.dgs["G"]["p_kw"] == pytest.approx(p_w / 1e3, abs=1e-9)
    assert result.dgs["G"]["q_kvar"] == pytest.approx(0.0, abs=1e-9)
    assert result.buses["A"]["v_pu"] == pytest.approx(v_set, abs=1e-10)
    assert result.buses["B"]["v_pu"] == pytest.approx(v_set * r_load / (r_line + r_load), abs=1e-10)
    # omega = omega* - kp P
    assert result.frequency_hz == pytest.approx((W0 - kp * p_w) / (2 * math.pi), abs=1e-9)


def test_droop_unit_feeding_an_rl_load_through_an_rl_line_follows_the_frequency():
    # The unit sees Z(omega) = R + j omega L. For a given omega, the Q-V droop
    # Q = V^2 X / |Z|^2 = (V* - V) Vb / kq is a quadratic in V; the P-omega droop
    # (omega* - omega) / kp = V^2 R / |Z|^2 then fixes omega (one scalar root).
    r_total, l_total, kp, kq, v_set = 0.3 + 25.0, 1.5e-3 + 30e-3, 1e-5, 1e-3, 1.0
    case = make_case(
        buses=[{"id": "A"}, {"id": "B"}],
        lines=[{"id": "L", "from": "A", "to": "B", "r_ohm": 0.3, "l_mh": 1.5}],
        loads=[{"id": "Z", "bus": "B", "r_ohm": 25.0, "l_mh": 30.0}],
        dgs=[{"id": "G", "bus": "A", "control": "droop", "kp": kp, "kq": kq, "v_set_pu": v_set}],
    )

    def volts(omega):
        z2 = r_total**2 + (omega * l_total) ** 2
        b = omega * l_total / z2  # Q = b V^2
        g = V_BASE_V / kq  # var per p.u. of voltage
        # b V^2 + g (V / Vb) - g v_set = 0, V in volts
        a2, a1, a0 = b, g / V_BASE_V, -g * v_set
        return (-a1 + math.sqrt(a1**2 - 4 * a2 * a0)) / (2 * a2)

    def p_balance(omega):
        z2 = r_total**2 + (omega * l_total) ** 2
        return (W0 - omega) / kp - volts(omega) ** 2 * r_total / z2

    omega = brentq(p_balance, W0 - 2.0, W0, xtol=1e-14)
    result = mgflow.solve(case, tol=1e-12)
    assert result.frequency_hz == pytest.approx(omega / (2 * math.pi), abs=1e-9)
    assert result.buses["A"]["v_pu"] == pytest.approx(volts(omega) / V_BASE_V, abs=1e-10)


def test_slack_feeding_a_constant_power_load_through_a_resistor():
    # V2 (Vs - V2) / r = P  =>  V2 = (Vs + sqrt(Vs^2 - 4 r P)) / 2, all in p.u.
    r_ohm, p_kw, v_s = 0.8, 12.0, 1.0
    case = make_case(
        buses=[{"id": "S"}, {"id": "B"}],
        lines=[{"id": "L", "from": "S", "to": "B", "r_ohm": r_ohm}],
        loads=[{"id": "P", "bus": "B", "p_kw": p_kw}],
        sources=[{"id": "GRID", "bus": "S", "kind": "slack", "v_pu": v_s}],
    )
    r, p = r_ohm / Z_BASE, p_kw * 1e3 / S_BASE_VA
    v2 = (v_s + math.sqrt(v_s**2 - 4 * r * p)) / 2
    result = mgflow.solve(case, tol=1e-12)
    assert result.buses["B"]["v_pu"] == pytest.approx(v2, abs=1e-10)
    assert result.buses["B"]["angle_deg"] == pytest.approx(0.0, abs=1e-10)
    assert result.sources["GRID"]["p_kw"] == pytest.approx(v_s * (v_s - v2) / r * S_BASE_VA / 1e3, abs=1e-8)


def _behind_reactance(x_ohm, **generator):
    """A 1 p.u. slack at S, a reactance x_ohm to B, and the source GEN at B."""
    return make_case(
        buses=[{"id": "S"}, {"id": "B"}],
        lines=[{"id": "L", "from": "S", "to": "B", "x_ohm": x_ohm}],
        sources=[{"id": "GRID", "bus": "S", "kind": "slack"}, {"id": "GEN", "bus": "B", **generator}],
    )


def test_pv_source_behind_a_reactance():
    # P = Vs V sin(delta) / X  and  Q_pv = (V^2 - Vs V cos(delta)) / X.
    x_ohm, p_kw, v_pv = 0.4, 20.0, 1.01
    case = _behind_reactance(x_ohm, kind="pv", p_kw=p_kw, v_pu=v_pv)
    x, p = x_ohm / Z_BASE, p_kw * 1e3 / S_BASE_VA
    delta = math.asin(p * x / v_pv)
    q = (v_pv**2 - v_pv * math.cos(delta)) / x
    result = mgflow.solve(case, tol=1e-12)
    assert math.radians(result.buses["B"]["angle_deg"]) == pytest.approx(delta, abs=1e-10)
    assert result.sources["GEN"]["q_kvar"] == pytest.approx(q * S_BASE_VA / 1e3, abs=1e-8)


def test_pq_source_and_exponential_load():
    # (Vs - V) V / r = p V^alpha - p_src, one scalar root.
    r_ohm, p_kw, alpha, p_src = 0.6, 15.0, 1.6, 4.0
    case = make_case(
        buses=[{"id": "S"}, {"id": "B"}],
        lines=[{"id": "L", "from": "S", "to": "B", "r_ohm": r_ohm}],
        loads=[{"id": "E", "bus": "B", "p_kw": p_kw, "alpha": alpha}],
        sources=[
            {"id": "GRID", "bus": "S", "kind": "slack"},
            {"id": "PV", "bus": "B", "kind": "pq", "p_kw": p_src, "q_kvar": 0},
        ],
    )
    r, p, ps = r_ohm / Z_BASE, p_kw / 10, p_src / 10
    v = brentq(lambda v: (1 - v) * v / r - p * v**alpha + ps, 0.5, 1.0, xtol=1e-15)
    assert mgflow.solve(case, tol=1e-12).buses["B"]["v_pu"] == pytest.approx(v, abs=1e-10)


def test_droop_unit_with_a_frequency_dependent_load_on_its_own_bus():
    # g_f (1 - nu) = p (1 + kpf (nu - 1))  and  g_q (V* - V) = q V^0 (1 + kqf (nu - 1)).
    kp, kq, p_kw, q_kvar, kpf, kqf = 1e-5, 2e-3, 4.0, 2.0, 3.0, -2.0
    case = make_case(
        buses=[{"id": "A"}],
        loads=[{"id": "F", "bus": "A", "p_kw": p_kw, "q_kvar": q_kvar, "kpf": kpf, "kqf": kqf}],
        dgs=[{"id": "G", "bus": "A", "control": "droop", "kp": kp, "kq": kq}],
    )
    g_f = W0 / (kp * S_BASE_VA)
    g_q = V_BASE_V / (kq * S_BASE_VA)
    p, q = p_kw / 10, q_kvar / 10
    nu = (g_f - p + p * kpf) / (g_f + p * kpf)
    v = 1.0 - q * (1 + kqf * (nu - 1)) / g_q
    result = mgflow.solve(case, tol=1e-12)
    assert result.frequency_hz == pytest.approx(50 * nu, abs=1e-10)
    assert result.buses["A"]["v_pu"] == pytest.approx(v, abs=1e-12)


def test_hierarchical_unit_restores_its_bus_and_the_frequency():
    # Restoration at the unit's own bus: |V| = v_ref, omega = omega*, a resistive load draws
    # P = v_ref^2 / R, so delta_m - delta_m0 = -kp P / ki and u_v = v_ref - V* (Q = 0).
    kp, ki, v_ref, r_load, angle0 = 2e-5, 4.0, 1.03, 20.0, 90.0
    case = make_case(
        buses=[{"id": "A"}],
        loads=[{"id": "R", "bus": "A", "r_ohm": r_load}],
        dgs=[{"id": "G", "bus": "A", "control": "hierarchical", "kp": kp, "kq": 1e-3, "v_set_pu": 1.0}],
        secondary={
            "frequency": {"bus": "A", "ki": ki, "angle0_deg": angle0},
            "voltage": [{"bus": "A", "v_ref_pu": v_ref, "dgs": ["G"]}],
        },
    )
    p_w = (v_ref * V_BASE_V) ** 2 / r_load
    result = mgflow.solve(case, tol=1e-12)
    assert result.frequency_hz == 50.0
    assert result.buses["A"]["v_pu"] == pytest.approx(v_ref, abs=1e-12)
    assert result.buses["A"]["angle_deg"] == pytest.approx(angle0 - math.degrees(kp * p_w / ki), abs=1e-9)
    assert result.secondary["u_w"] == pytest.approx(kp * p_w, abs=1e-9)
    assert result.secondary["u_v"]["A"] == pytest.approx(v_ref - 1.0, abs=1e-10)
    assert result.dgs["G"]["p_kw"] == pytest.approx(p_w / 1e3, abs=1e-9)


def test_line_shunt_capacitance_at_no_load():
    # An open-ended line: the far end draws only its half of the charging, j b/2 V^2; with a
    # resistive series branch the voltage rises by the Ferranti effect, solved in closed form:
    # V2 = Vs / (1 + j r b/2) in p.u. (current through r is j b/2 V2).
    r_ohm, c_uf = 0.5, 400.0
    case = make_case(
        buses=[{"id": "S"}, {"id": "B"}],
        lines=[{"id": "L", "from": "S", "to": "B", "r_ohm": r_ohm, "c_uf": c_uf}],
        loads=[{"id": "tiny", "bus": "B", "p_kw": 0.0}],
        sources=[{"id": "GRID", "bus": "S", "kind": "slack"}],
    )
    r, b = r_ohm / Z_BASE, W0 * c_uf * 1e-6 * Z_BASE
    v2 = 1.0 / (1 + 1j * r * b / 2)
    result = mgflow.solve(case, tol=1e-12)
    assert result.buses["B"]["v_pu"] == pytest.approx(abs(v2), abs=1e-12)
    assert math.radians(result.buses["B"]["angle_deg"]) == pytest.approx(math.atan2(v2.imag, v2.real), abs=1e-12)


def test_enforced_reactive_limit_holds_a_pv_source_and_lets_its_voltage_go():
    # Behind a reactance from a 1 p.u. slack, a pv source asking for 1.02 p.u. needs
    # Q = (V^2 - V cos d) / X; capped at q_max it becomes a pq source at q_max.
    x_ohm, p_kw, q_max = 0.4, 20.0, 5.0
    case = _behind_reactance(x_ohm, kind="pv", p_kw=p_kw, v_pu=1.02, q_max_kvar=q_max)
    free = mgflow.solve(case, tol=1e-12)
    assert free.sources["GEN"]["q_kvar"] > q_max and any("outside its limits" in w for w in free.warnings)
    held = mgflow.solve_with_q_limits(case, tol=1e-12)
    assert held.sources["GEN"]["q_kvar"] == pytest.approx(q_max, abs=1e-9)
    assert held.buses["B"]["v_pu"] < 1.02
    assert any("held at its reactive limit" in w for w in held.warnings)
    # and the held point is the pq case written by hand
    pq = _behind_reactance(x_ohm, kind="pq", p_kw=p_kw, q_kvar=q_max)
    assert held.buses["B"]["v_pu"] == pytest.approx(mgflow.solve(pq, tol=1e-12).buses["B"]["v_pu"], abs=1e-12)
