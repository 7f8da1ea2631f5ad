"""``mgflow scan`` against closed forms and an admittance matrix assembled here by hand."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import CASES, rl_shunt_case

import mgflow
from mgflow.cli import main
from mgflow.network import Admittance, compile_network
from mgflow.scan.resonance import switching_bands
from mgflow.scan.run import scan

R_OHM, L_MH, Q_KVAR, V_KV, F_HZ = 0.5, 2.0, 40.0, 0.4, 50.0


def _tank():
    """A slack behind a series RL line feeding a bus with a capacitor: RL || C at B1."""
    return rl_shunt_case(R_OHM, L_MH, Q_KVAR, V_KV, F_HZ)


def test_a_tanks_parallel_resonance_and_peak_are_the_closed_form():
    r, ind = R_OHM, L_MH * 1e-3
    c = Q_KVAR * 1e3 / ((V_KV * 1e3) ** 2 * 2 * math.pi * F_HZ)  # Q = V_ll^2 omega* C
    # |Z|^2 = (R^2 + w^2 L^2) / ((1 - w^2 L C)^2 + w^2 R^2 C^2), largest where
    # w^2 = sqrt(1 + 2 R^2 C / L) / (L C) - R^2 / L^2
    w = math.sqrt(math.sqrt(1 + 2 * r * r * c / ind) / (ind * c) - r * r / (ind * ind))
    z_peak = abs((r + 1j * w * ind) / (1 - w * w * ind * c + 1j * w * r * c))
    result = scan(_tank(), buses=("B1",), f_min_hz=50, f_max_hz=5000, points=400)
    (peak,) = [res for res in result.resonances if res.kind == "parallel"]
    assert peak.f_hz == pytest.approx(w / (2 * math.pi), rel=1e-9)
    assert peak.z_ohm == pytest.approx(z_peak, rel=1e-9)
    # quality: f0 over the half-power width, against the same closed form solved here
    omegas = np.linspace(0.5 * w, 1.5 * w, 2_000_001)
    z = np.abs((r + 1j * omegas * ind) / (1 - omegas**2 * ind * c + 1j * omegas * r * c))
    above = omegas[z >= z_peak / math.sqrt(2)]
    assert peak.quality == pytest.approx(w / (above[-1] - above[0]), rel=1e-4)
    assert np.all(result.z_ohm[:, 0] != 0)


def test_the_scan_at_the_nominal_frequency_is_the_inverse_of_the_admittance_built_by_hand():
    case = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    net = compile_network(case)
    pf = mgflow.solve(case)
    y = Admittance(net).at(1.0).toarray()
    # power loads as the admittance conj(S) / |V|^2 of their power-flow power
    loads = pf.loads
    for load_id, node in zip(net.power_loads.ids, net.power_loads.node, strict=True):
        s_pu = (loads[load_id]["p_kw"] + 1j * loads[load_id]["q_kvar"]) * 1e3 / net.s_base_va
        y[node, node] += np.conj(s_pu) / pf.buses[net.node_ids[node]]["v_pu"] ** 2
    # each unit's filter, from the case file: the inductor to ground (bridge shorted) beside C
    omega = 2 * math.pi * case.base["f_hz"]
    for dg, node in zip(case.dgs, net.units.node, strict=True):
        z_base = net.node_v_base_kv[node] ** 2 / (net.s_base_va * 1e-6)
        flt = dg["filter"]
        y[node, node] += z_base / (flt["r_ohm"] + 1j * omega * flt["l_mh"] * 1e-3)
        y[node, node] += 1j * omega * flt["c_uf"] * 1e-6 * z_base
    # a slack or pv source holds its bus's voltage: that node is shorted
    held = {net.node_ids.index(src["bus"]) for src in case.sources if src["kind"] in ("slack", "pv")}
    assert held  # hierarchical_12bus has one: the test covers the shorting
    kept = [k for k in range(net.n_node) if k not in held]
    z_base = net.node_v_base_kv**2 / (net.s_base_va * 1e-6)
    expected = np.zeros(net.n_node, dtype=complex)
    expected[kept] = np.diag(np.linalg.inv(y[np.ix_(kept, kept)])) * z_base[kept]
    result = scan(case, f_min_hz=25.0, f_max_hz=100.0, points=3, transfer=(("B3", "B9"),))
    assert result.shorted == [net.node_ids[k] for k in sorted(held)]
    assert result.f_hz[1] == pytest.approx(50.0, rel=1e-14)  # the middle point is f* (geometric)
    np.testing.assert_allclose(result.z_ohm[1], expected, rtol=1e-10)
    i, j = (kept.index(net.node_ids.index(b)) for b in ("B3", "B9"))
    transfer = np.linalg.inv(y[np.ix_(kept, kept)])[j, i] * np.sqrt(z_base[kept[i]] * z_base[kept[j]])
    assert result.z_transfer_ohm[1, 0] == pytest.approx(transfer, rel=1e-10)
    # The time domain's law for the power loads: the same at f* to the positive sequence,
    # its conjugate admittance to the negative one; the other elements are reciprocal.
    law = scan(case, f_min_hz=25.0, f_max_hz=100.0, points=3, power_loads="admittance")
    np.testing.assert_allclose(law.z_ohm[1], expected, rtol=1e-10)
    for load_id, node in zip(net.power_loads.ids, net.power_loads.node, strict=True):
        s_pu = (loads[load_id]["p_kw"] + 1j * loads[load_id]["q_kvar"]) * 1e3 / net.s_base_va
        y[node, node] += (
            s_pu / pf.buses[net.node_ids[node]]["v_pu"] ** 2 - np.conj(s_pu) / pf.buses[net.node_ids[node]]["v_pu"] ** 2
        )
    negative = np.zeros(net.n_node, dtype=complex)
    negative[kept] = np.diag(np.linalg.inv(y[np.ix_(kept, kept)])) * z_base[kept]
    np.testing.assert_allclose(law.z_negative_ohm[1], negative, rtol=1e-10)
    assert np.max(np.abs(law.z_negative_ohm[1] - law.z_ohm[1])) > 1e-3 * np.max(np.abs(law.z_ohm[1]))


def test_spwm_bands_are_the_characteristic_sidebands():
    orders = [h for _, h in switching_bands(39)]
    assert orders == [35, 37, 41, 43, 73, 77, 79, 83, 113, 115, 119, 121]


def test_resonance_3dg_finds_the_parallel_resonance_near_the_switching_band_at_n1():
    """The thesis names a parallel resonance at 2160 Hz at N1 with m_f = 39; with this
    case's numbers (its header says which are mgflow's) the scan finds one at 2060 Hz, order
    34.3, within 5 % of the 35th band (and a series one at 2194 Hz, between the 35th and
    37th): both warned of."""
    result = scan(mgflow.load_case(CASES / "resonance_3dg.yaml"), buses=("N1",))
    near = [r for r in result.resonances if 1900 < r.f_hz < 2300]
    kinds = {r.kind: r.f_hz for r in near}
    assert kinds["parallel"] == pytest.approx(2060.35, rel=1e-5)
    assert {w.band_order for w in result.warnings if abs(w.f_hz - kinds["parallel"]) < 1} == {35}


def test_the_command_writes_its_tables_and_refuses_what_it_cannot_do(tmp_path):
    runner = CliRunner()
    out = tmp_path / "out"
    result = runner.invoke(
        main,
        [
            "scan",
            str(CASES / "resonance_3dg.yaml"),
            "--bus",
            "N1",
            "--points",
            "500",
            "--out",
            str(out),
            "--plot",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "WARNING: resonance at N1" in result.output
    header = (out / "impedance.csv").read_text().splitlines()[0]
    assert header == "f_hz,N1.z_ohm,N1.phase_deg"
    assert (out / "resonances.csv").read_text().startswith("bus,kind,f_hz,order,z_ohm,quality")
    assert json.loads((out / "scan.json").read_text())["status"] == "resonance_near_switching"
    assert (out / "impedance.png").stat().st_size > 10_000
    bad = runner.invoke(main, ["scan", str(CASES / "resonance_3dg.yaml"), "--bus", "N9"])
    assert bad.exit_code == 2 and "no node N9" in bad.output
    loop = runner.invoke(main, ["scan", str(CASES / "resonance_3dg.yaml"), "--units", "closed-loop", "--harmonics"])
    assert loop.exit_code == 2 and "passive units" in loop.output


def test_the_sparse_and_the_dense_assembly_give_one_matrix():
    """Large networks take the sparse route, small ones the stacked dense one: the two
    assemblies (a pattern summed into, products with scatter matrices) agree."""
    from mgflow.scan.network import admittance_at, admittance_stack, scan_network

    sn = scan_network(mgflow.load_case(CASES / "grid_feeder.yaml"))
    nu = np.array([0.3, 1.0, 7.7, 61.0])
    stack = admittance_stack(sn, nu)
    for k, w in enumerate(nu):
        np.testing.assert_allclose(admittance_at(sn, float(w)).toarray(), stack[k], rtol=1e-13, atol=1e-13)


def _ratios(case, orbit, power_loads):
    """Per node and predicted order: the switched orbit's amplitude over the prediction's."""
    predicted = scan(case, f_min_hz=40.0, f_max_hz=60.0, points=3, harmonics=True, power_loads=power_loads).harmonics
    amplitudes = {row["id"]: row["amplitudes_pu"] for row in orbit.harmonics}
    return {
        (bus, int(h)): amplitudes[bus][int(h) - 1] / predicted.amplitude_pu[j, k]
        for k, bus in enumerate(predicted.buses)
        for j, h in enumerate(predicted.orders)
        if h <= len(amplitudes[bus])
    }


def test_the_predicted_sidebands_are_the_switched_orbits_with_the_time_domains_power_loads(tmp_path):
    """The frequency domain against the time domain (a second implementation), pss_3dg. The
    switched model carries its power load LD2 as conj(S)/|V|^2 on the space vector at every
    frequency; predicted with that law (--power-loads admittance), every sideband at every
    node is the orbit's within 5 % (measured 4.6 %, DG1's 17th), the m_f -+ 2 and
    2 m_f +- 1 pairs within 1.5 % (measured 0.9 %): what is left is the controls' and the
    sampling's. With LD2 as the R-L that draws its power (the scan's default), the 2 m_f
    group at the buses is half the prediction (measured 0.45-0.63): the load's law, not the
    controls, made that gap."""
    case = mgflow.load_case(CASES / "pss_3dg.yaml")
    orbit = mgflow.pss(case, floquet_count=1)
    same_law = _ratios(case, orbit, "admittance")
    assert all(abs(r - 1) < 0.05 for r in same_law.values())
    assert all(abs(r - 1) < 0.015 for (_, h), r in same_law.items() if h in (19, 23, 41, 43))
    impedance = _ratios(case, orbit, "impedance")
    assert all(r < 0.7 for (bus, h), r in impedance.items() if bus.startswith("B") and h in (37, 41, 43, 47))
    out = tmp_path / "out"
    result = CliRunner().invoke(
        main, ["scan", str(CASES / "pss_3dg.yaml"), "--harmonics", "--points", "50", "--out", str(out)]
    )
    assert result.exit_code == 0 and "predicted switching harmonics" in result.output
    assert (out / "harmonics.csv").read_text().startswith("bus,order,amplitude_pu,pct")


def test_the_predicted_carrier_pair_is_the_switched_orbits_on_pss_9dg(pss_9dg_orbit):
    """pss_9dg (m_f 200, four power loads): the 198th and 202nd at every node within 1 % of
    the orbit (measured 0.3 %) with the time domain's power-load law; with the R-L law they
    were 0.28 and 2.6 times apart at the PCC."""
    case, orbit = pss_9dg_orbit  # mgflow.pss(case) from its power flow, shared with test_pss
    same_law = _ratios(case, orbit, "admittance")
    pair = [r for (_, h), r in same_law.items() if h in (198, 202)]
    assert len(pair) == 2 * 27
    assert all(abs(r - 1) < 0.01 for r in pair)


def test_transfer_impedances_are_reciprocal_and_written(tmp_path):
    """A network of lines, shunts and loads (no phase shifter) is reciprocal: Z_ij = Z_ji at
    every frequency."""
    case = mgflow.load_case(CASES / "resonance_3dg.yaml")
    result = scan(case, ("N1",), points=200, transfer=(("N1", "N2"), ("N2", "N1")))
    np.testing.assert_allclose(result.z_transfer_ohm[:, 0], result.z_transfer_ohm[:, 1], rtol=1e-10)
    assert np.all(np.abs(result.z_transfer_ohm[:, 0]) > 0)
    out = tmp_path / "out"
    cli = CliRunner().invoke(
        main, ["scan", str(CASES / "resonance_3dg.yaml"), "--bus", "N1", "--transfer", "N1:N2", "--out", str(out)]
    )
    assert cli.exit_code == 0, cli.output
    assert (out / "impedance.csv").read_text().splitlines()[0] == (
        "f_hz,N1.z_ohm,N1.phase_deg,N1~N2.z_ohm,N1~N2.phase_deg"
    )
    bad = CliRunner().invoke(main, ["scan", str(CASES / "resonance_3dg.yaml"), "--transfer", "N1-N2"])
    assert bad.exit_code == 2 and "FROM:TO" in bad.output


def test_resonance_3dg_the_switched_orbit_shows_the_harmonics_the_scan_predicts_near_its_resonance(
    resonance_orbit,
):
    """The m_f -+ 2 pair (37th, 41st) around N1's resonances (34.3 parallel, 36.6 series):
    predicted from the scan (the sidebands behind the filters, through Z(f)) and taken from
    the switched periodic orbit of ``mgflow pss`` (a second implementation, in the time
    domain), each within 1 % (measured 0.3 % and 0.1 %); at N1 both are more than twice their
    value at DG1's capacitor, where the converter makes them: the network amplifies them."""
    case, switched = resonance_orbit  # mgflow.pss(case, floquet_count=1), shared with test_pss
    orbit = {row["id"]: row["amplitudes_pu"] for row in switched.harmonics}
    predicted = scan(case, f_min_hz=50.0, f_max_hz=70.0, points=3, harmonics=True).harmonics
    for order in (37, 41):
        j = list(predicted.orders).index(order)
        at = {bus: predicted.amplitude_pu[j, predicted.buses.index(bus)] for bus in ("N1", "DG1.c")}
        assert orbit["N1"][order - 1] == pytest.approx(at["N1"], rel=1e-2)
        assert orbit["N1"][order - 1] > 2 * orbit["DG1.c"][order - 1]
        assert at["N1"] > 2 * at["DG1.c"]


def test_a_case_without_a_voltage_base_is_scanned_in_per_unit_and_says_so(tmp_path):
    """MATPOWER's case14 gives no baseKV: no ohm can be reported, and NaN must not pass for
    an impedance (it would hide every resonance). The p.u. scan is the ohm one over the base:
    the same case with a voltage base given, divided by its Z_base."""
    case = mgflow.load_case(CASES / "case14.m")
    result = scan(case, ("4",), 100.0, 3000.0, 300)
    assert result.z_unit == "pu" and "no voltage base" in result.notes[0]
    assert np.all(np.isfinite(result.z_ohm)) and result.resonances
    based = mgflow.Case.from_dict({**case.to_dict(), "base": {**case.base, "v_kv": 11.0}})
    z_base = 11.0**2 / (case.base["s_kva"] * 1e-3)
    np.testing.assert_allclose(scan(based, ("4",), 100.0, 3000.0, 300).z_ohm / z_base, result.z_ohm, rtol=1e-12)
    out = tmp_path / "out"
    cli = CliRunner().invoke(
        main, ["scan", str(CASES / "case14.m"), "--bus", "4", "--points", "100", "--out", str(out)]
    )
    assert cli.exit_code == 0, cli.output
    assert (out / "impedance.csv").read_text().splitlines()[0] == "f_hz,4.z_pu,4.phase_deg"
    assert (out / "resonances.csv").read_text().startswith("bus,kind,f_hz,order,z_pu,quality")


def test_the_sparse_route_scans_and_refines_as_the_dense_one(monkeypatch):
    """Large networks take a sparse LU a frequency (the grid in chunks, the refinement one
    frequency at a time): forced onto a 12-bus case, it gives the dense route's impedances
    and resonances."""
    import mgflow.scan.network as network

    case = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    dense = scan(case, points=300, transfer=(("B3", "B9"),))
    monkeypatch.setattr(network, "DENSE_MAX", 0)
    sparse = scan(case, points=300, transfer=(("B3", "B9"),))
    np.testing.assert_allclose(sparse.z_ohm, dense.z_ohm, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sparse.z_transfer_ohm, dense.z_transfer_ohm, rtol=1e-10)
    assert [(r.bus, r.kind) for r in sparse.resonances] == [(r.bus, r.kind) for r in dense.resonances]
    assert [r.f_hz for r in sparse.resonances] == pytest.approx([r.f_hz for r in dense.resonances], rel=1e-9)
