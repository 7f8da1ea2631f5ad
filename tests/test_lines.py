"""Line models (``short``, ``pi``, ``distributed``) against closed forms: the lossless
line's input impedance, the convergence of a chain of π sections, the equivalent π at f*
built here with complex arithmetic, and the scan's series and parallel resonances."""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
import scipy.optimize
import yaml
from click.testing import CliRunner

import mgflow
from mgflow.cli import main
from mgflow.kinds import line_models
from mgflow.network import branch_values, compile_network
from mgflow.scan.run import scan

V_KV, F_HZ, S_KVA = 0.4, 50.0, 100.0
R_KM, L_KM, C_KM, LENGTH = 0.2, 0.3, 0.25, 2.0  # ohm/km, mH/km, uF/km, km: a cable


def _case(lines, buses, **tables):
    return mgflow.Case.from_dict(
        {
            "mgflow": 1,
            "name": "lines",
            "base": {"s_kva": S_KVA, "v_kv": V_KV, "f_hz": F_HZ},
            "buses": [b if isinstance(b, dict) else {"id": b} for b in buses],
            "lines": lines,
            "sources": [{"id": "G", "bus": "B0", "kind": "slack", "v_pu": 1.0}],
            **tables,
        }
    )


def _distributed(line_id, a, b, r_km=R_KM, length=LENGTH):
    return {
        "id": line_id,
        "from": a,
        "to": b,
        "model": "distributed",
        "length_km": length,
        "r_ohm_per_km": r_km,
        "l_mh_per_km": L_KM,
        "c_uf_per_km": C_KM,
    }


def test_a_lossless_line_shorted_at_its_end_is_zc_tan_beta_l():
    """Z_in = j Z_c tan(beta l), Z_c = sqrt(L / C), beta = omega sqrt(L C), across two
    quarter-wave poles."""
    case = _case([_distributed("L", "B1", "B0", r_km=0.0)], ["B0", "B1"])
    result = scan(case, ("B1",), 100.0, 200_000.0, 400)
    inductance, capacitance = L_KM * 1e-3 * LENGTH, C_KM * 1e-6 * LENGTH
    w = 2 * math.pi * result.f_hz
    expected = 1j * math.sqrt(inductance / capacitance) * np.tan(w * math.sqrt(inductance * capacitance))
    np.testing.assert_allclose(result.z_ohm[:, 0], expected, rtol=1e-9)
    assert w[-1] * math.sqrt(inductance * capacitance) > 1.5 * math.pi  # past the first pole and zero


def _chain(n):
    """The cable as n π sections in series, open at its far end."""
    buses = ["B0", *(f"C{k}" for k in range(1, n + 1))]
    section = {"r_ohm": R_KM * LENGTH / n, "l_mh": L_KM * LENGTH / n, "c_uf": C_KM * LENGTH / n}
    lines = [{"id": f"S{k}", "from": buses[k], "to": buses[k + 1], **section} for k in range(n)]
    return _case(lines, buses), buses[-1]


def test_a_chain_of_pi_sections_converges_to_the_distributed_line_at_second_order():
    """At 8 kHz (beta l = 1.9 rad) the error of n sections falls as 1 / n^2."""
    exact = scan(_case([_distributed("L", "B0", "B1")], ["B0", "B1"]), ("B1",), 7_999.0, 8_001.0, 3).z_ohm[1, 0]
    errors = []
    for n in (4, 8, 16, 32):
        case, end = _chain(n)
        errors.append(abs(scan(case, (end,), 7_999.0, 8_001.0, 3).z_ohm[1, 0] / exact - 1))
    rates = [errors[k] / errors[k + 1] for k in range(3)]
    assert rates == pytest.approx([4.0, 4.0, 4.0], rel=0.05)
    assert errors[-1] < 1e-3


def test_at_the_fundamental_the_power_flow_equals_the_equivalent_pi_built_by_hand():
    """The exact π at f* from the hyperbolic functions (cmath, here): its series impedance
    as a π line and its lossy end shunts as bus conductances and capacitors; both cases'
    power flows agree to 1e-9."""
    loads = [{"id": "D", "bus": "B1", "p_kw": 40.0, "q_kvar": 15.0}]
    distributed = _case([_distributed("L", "B0", "B1")], ["B0", "B1"], loads=loads)
    w = 2 * math.pi * F_HZ
    z = (R_KM + 1j * w * L_KM * 1e-3) * LENGTH
    y = 1j * w * C_KM * 1e-6 * LENGTH
    theta = cmath.sqrt(z * y)
    z_series = z * cmath.sinh(theta) / theta
    y_half = y / 2 * cmath.tanh(theta / 2) / (theta / 2)
    v2 = (V_KV * 1e3) ** 2
    shunt = {"gs_kw": y_half.real * v2 / 1e3, "bs_kvar": y_half.imag * v2 / 1e3}
    lumped = mgflow.Case.from_dict(
        {
            **distributed.to_dict(),
            "buses": [{"id": "B0", **shunt}, {"id": "B1", **shunt}],
            "lines": [{"id": "L", "from": "B0", "to": "B1", "r_ohm": z_series.real, "x_ohm": z_series.imag}],
        }
    )
    a, b = mgflow.solve(distributed, tol=1e-12), mgflow.solve(lumped, tol=1e-12)
    assert a.buses["B1"]["v_pu"] == pytest.approx(b.buses["B1"]["v_pu"], abs=1e-9)
    assert a.buses["B1"]["angle_deg"] == pytest.approx(b.buses["B1"]["angle_deg"], abs=1e-7)
    assert a.sources["G"]["p_kw"] == pytest.approx(b.sources["G"]["p_kw"], rel=1e-9)
    assert a.sources["G"]["q_kvar"] == pytest.approx(b.sources["G"]["q_kvar"], rel=1e-9)


@pytest.mark.parametrize("nu", [0.97, 1.0, 40.0, 163.0])
def test_the_distributed_lines_frequency_derivative_is_the_difference_quotient(nu):
    """The Newton Jacobian's d/dnu of the exact two-port (series near theta = 0 and the
    closed forms beyond) against a central difference."""
    net = compile_network(_case([_distributed("L", "B0", "B1")], ["B0", "B1"]))
    assert (net.branches.model == line_models.DISTRIBUTED).all()
    deriv = branch_values(net.branches, nu, derivative=True)
    h = 1e-6 * nu
    up = branch_values(net.branches, nu + h)
    down = branch_values(net.branches, nu - h)
    for name in ("yff", "yft", "ytf", "ytt"):
        quotient = (getattr(up, name) - getattr(down, name)) / (2 * h)
        np.testing.assert_allclose(getattr(deriv, name), quotient, rtol=1e-6)


def test_the_hyperbolic_ratios_are_the_closed_forms_either_side_of_the_series_threshold():
    """Below |theta^2| = 1e-3 the ratios are Taylor series, above the closed forms: both
    against sinh and tanh of the complex theta evaluated here (cmath)."""
    r, x, b = 0.3, 1.0, 1e-3
    for theta2 in (0.999e-3, 1.001e-3):
        nu = math.sqrt(theta2 / (x * b))  # |z y| ~ nu^2 x b where r << nu x
        line = line_models.uniform_line(r, x, b, nu)
        z, y = r + 1j * nu * x, 1j * nu * b
        theta = cmath.sqrt(z * y)
        assert complex(*line.z_series) == pytest.approx(z * cmath.sinh(theta) / theta, rel=1e-14)
        assert complex(*line.y_half) == pytest.approx(y / 2 * cmath.tanh(theta / 2) / (theta / 2), rel=1e-14)


def test_series_and_parallel_resonances_are_the_closed_forms_minimum_and_maximum():
    """Slack -(R1, L1)- B1 -(R2, L2)- B2 with a capacitor at B2: at B1 the branches
    (R1 + j w L1) || (R2 + j w L2 + 1 / (j w C)) make a parallel resonance (L1 against the
    capacitive branch) below the branch's own series one; both, found by the scan, against
    the closed form's extrema, the zeros of d|Z|^2/domega, found here."""
    r1, l1, r2, l2, q_kvar = 0.2, 3.0, 0.05, 0.4, 30.0
    case = _case(
        [
            {"id": "L1", "from": "B0", "to": "B1", "r_ohm": r1, "l_mh": l1},
            {"id": "L2", "from": "B1", "to": "B2", "r_ohm": r2, "l_mh": l2},
        ],
        ["B0", "B1", {"id": "B2", "bs_kvar": q_kvar}],
    )
    c = q_kvar * 1e3 / ((V_KV * 1e3) ** 2 * 2 * math.pi * F_HZ)

    def z_and_slope(f):
        """Z and dZ/domega of the closed form."""
        w = 2 * math.pi * f
        a, b = r1 + 1j * w * l1 * 1e-3, r2 + 1j * w * l2 * 1e-3 + 1 / (1j * w * c)
        da, db = 1j * l1 * 1e-3, 1j * l2 * 1e-3 - 1 / (1j * w * w * c)
        return a * b / (a + b), (da * b * b + db * a * a) / (a + b) ** 2

    def slope(f):  # d|Z|^2 / domega, zero at both extrema
        z, dz = z_and_slope(f)
        return 2 * (z.conjugate() * dz).real

    found = {r.kind: r for r in scan(case, ("B1",), 50.0, 20_000.0, 500).resonances}
    assert set(found) == {"series", "parallel"}
    assert found["parallel"].f_hz < found["series"].f_hz
    for resonance in found.values():
        f0 = scipy.optimize.brentq(slope, 0.99 * resonance.f_hz, 1.01 * resonance.f_hz, xtol=1e-14, rtol=1e-15)
        assert resonance.f_hz == pytest.approx(f0, rel=1e-9)
        assert resonance.z_ohm == pytest.approx(abs(z_and_slope(f0)[0]), rel=1e-9)


def test_line_models_take_their_own_keys_and_lumped_studies_refuse_a_distributed_line(tmp_path):
    good = _distributed("L", "B0", "B1")
    for change, message in [
        ({"length_km": None}, "needs length_km"),
        ({"c_uf": 1.0}, "c_uf is for a lumped line"),
        ({"model": "pi", "r_ohm": 0.1, "l_mh": 0.2}, "length_km is for model: distributed"),
    ]:
        line = {k: v for k, v in {**good, **change}.items() if v is not None}
        with pytest.raises(mgflow.CaseError, match=message):
            _case([line], ["B0", "B1"])
    with pytest.raises(mgflow.CaseError, match="a short line has no charging"):
        _case([{"id": "L", "from": "B0", "to": "B1", "model": "short", "r_ohm": 0.1, "c_uf": 1.0}], ["B0", "B1"])
    path = tmp_path / "cable.yaml"
    loads = [{"id": "D", "bus": "B1", "p_kw": 40.0, "q_kvar": 15.0}]
    path.write_text(yaml.safe_dump(_case([good], ["B0", "B1"], loads=loads).to_dict()))
    assert CliRunner().invoke(main, ["solve", str(path)]).exit_code == 0
    refused = CliRunner().invoke(main, ["modes", str(path)])
    assert refused.exit_code == 2 and "lines[L].model" in refused.output and "model: pi" in refused.output
