"""``mgflow scan --units closed-loop`` against the time domain (a current source injected in
``mgflow simulate``) and against the passive scan where the model has no controls."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import scipy.integrate
from click.testing import CliRunner
from conftest import CASES
from test_scan import _tank

import mgflow
from mgflow.cli import main
from mgflow.dynamics.events import Event
from mgflow.dynamics.simulate import DEFAULT_ATOL, simulate
from mgflow.network import compile_network
from mgflow.scan.closed_loop import closed_loop
from mgflow.scan.run import scan


def _injected(case, node: str, f_hz: float, t_end_s: float = 0.6, dt_s: float = 1e-5) -> complex:
    """V / I at f_hz from a simulation with a 1e-3 p.u. current source into ``node`` from
    t = 0: both turned to the stationary frame (the frame's angle integrated from its speed
    where a droop unit carries it) and fitted, over the last 0.2 s, by least squares on
    e^{j 2 pi f t}, the operating point's e^{j omega_1 t} and the mirror e^{j (2 omega_1 - 2 pi f) t}."""
    sim = simulate(case, t_end_s, events=[Event(0.0, "inject", node, {"i_pu": 1e-3, "f_hz": f_hz})], dt_out_s=dt_s)
    net = compile_network(case)
    t = sim.time_s
    frame_nu = np.ones_like(t) if net.frequency_fixed else sim.column(f"{net.units.ids[0]}.nu")
    theta = scipy.integrate.cumulative_trapezoid(net.omega_nom_rad_s * frame_nu, t, initial=0.0)
    turn = np.exp(1j * theta)
    v = (sim.column(f"{node}.v_d") + 1j * sim.column(f"{node}.v_q")) * turn
    i = (sim.column(f"{node}.inj_d") + 1j * sim.column(f"{node}.inj_q")) * turn
    omega_1 = net.omega_nom_rad_s * frame_nu[0]
    last = t >= t_end_s - 0.2
    w = 2 * math.pi * f_hz
    basis = np.exp(1j * np.outer(t[last], [w, omega_1, 2 * omega_1 - w]))
    fit_v = np.linalg.lstsq(basis, v[last], rcond=None)[0]
    fit_i = np.linalg.lstsq(basis, i[last], rcond=None)[0]
    return complex(fit_v[0] / fit_i[0])


@pytest.mark.parametrize(
    ("name", "node", "f_hz"),
    [
        ("hierarchical_12bus", "B3", 75.0),
        ("hierarchical_12bus", "B3", 300.0),
        ("hierarchical_12bus", "B3", 1100.0),
        ("hierarchical_12bus", "B3", -120.0),  # negative sequence
        ("droop_12bus", "B4", 300.0),  # the frame turns with DG1, whose angle the probe moves
    ],
)
def test_the_closed_loop_impedance_is_the_time_domains_response_to_an_injected_current(name, node, f_hz):
    """The issue asks 1e-3 at three frequencies; measured 2e-7 to 3e-5 (the least-squares
    fit is exact for a linear response; what is left is the nonlinearity at 1e-3 p.u. and
    IDAS's tolerance)."""
    case = mgflow.load_case(CASES / f"{name}.yaml")
    loop = closed_loop(case, (node,))
    expected = loop.impedances_pu(np.array([f_hz]), np.array([0]), np.array([0]))[0, 0]
    assert _injected(case, node, f_hz) == pytest.approx(expected, rel=1e-4)


def test_without_controls_the_closed_loop_scan_is_the_passive_one():
    """A slack, an RL line and a capacitor: the linearised time-domain model (current and
    voltage states, no control) and the phasor admittance matrix are two formulations of
    one circuit. Both sequences equal the passive Z(f)."""
    f = np.geomspace(5.0, 20_000.0, 300)
    passive = scan(_tank(), ("B1",), 5.0, 20_000.0, 300)
    loop = scan(_tank(), ("B1",), 5.0, 20_000.0, 300, units="closed-loop")
    np.testing.assert_allclose(loop.f_hz, f, rtol=1e-14)
    np.testing.assert_allclose(loop.z_ohm, passive.z_ohm, rtol=1e-10)
    np.testing.assert_allclose(loop.z_negative_ohm, passive.z_ohm, rtol=1e-10)
    assert [r.f_hz for r in loop.resonances] == pytest.approx([r.f_hz for r in passive.resonances], rel=1e-9)


def test_the_modal_form_equals_solving_every_frequency():
    """Z from one eigendecomposition against a dense solve of (s I - A) at each frequency."""
    import dataclasses

    case = mgflow.load_case(CASES / "droop_12bus.yaml")
    nodes = ("B3", "B9", "DG2.c")
    loop = closed_loop(case, nodes)
    assert loop.modal
    direct = dataclasses.replace(loop, modal=False)
    f = np.concatenate([-np.geomspace(10, 5000, 40), np.geomspace(10, 5000, 40)])
    into, seen = np.array([0, 1, 2, 0]), np.array([0, 1, 2, 2])
    np.testing.assert_allclose(loop.impedances_pu(f, into, seen), direct.impedances_pu(f, into, seen), rtol=1e-9)


def test_the_command_writes_both_sequences_and_names_a_droop_islands_pole(tmp_path):
    out = tmp_path / "out"
    args = ["scan", str(CASES / "resonance_3dg.yaml"), "--bus", "N1", "--units", "closed-loop", "--points", "400"]
    result = CliRunner().invoke(main, [*args, "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "impedance.csv").read_text().splitlines()[0] == (
        "f_hz,N1.z_ohm,N1.phase_deg,N1.zn_ohm,N1.zn_phase_deg"
    )
    summary = json.loads((out / "scan.json").read_text())
    assert summary["units"] == "closed-loop"
    (note,) = summary["notes"]
    f1 = mgflow.solve(mgflow.load_case(CASES / "resonance_3dg.yaml")).frequency_hz
    assert f"{f1:.6f} Hz" in note
    assert all(abs(r["f_hz"] / f1 - 1) > 1e-4 for r in summary["resonances"])


def test_the_shipped_inject_events_run_and_write_the_sources_current(tmp_path):
    events = CASES / "events" / "inject_12bus.yaml"
    args = ["simulate", str(CASES / "hierarchical_12bus.yaml"), "--t-end", "0.2", "--dt-out", "1e-4"]
    result = CliRunner().invoke(main, [*args, "--events", str(events), "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "current 0.001 p.u. at 300 Hz" in result.output
    assert "unstable" not in result.output  # the source's own rotation is no mode of the microgrid
    rows = np.genfromtxt(tmp_path / "timeseries.csv", delimiter=",", names=True)
    steps = int(re.search(r"(\d+) steps", result.output).group(1))
    after, before = rows["time_s"] > 0.1 + 1e-9, rows["time_s"] < 0.1 - 1e-9
    # A rotation keeps its magnitude; IDAS keeps it to its tolerance, an error that adds up
    # a step at a time (measured 1.1e-9 after 0.1 s).
    np.testing.assert_allclose(rows["B3inj_pu"][after], 1e-3, atol=steps * DEFAULT_ATOL)
    assert np.all(rows["B3inj_pu"][before] < 1e-20)
