"""Work is estimated before it is started: a pss period map, a pss start of N periods, a
scan's grid and a sweep's points above their caps (mgflow.bounds) are refused with exit 2,
the key or option that made them and the estimate, before anything large is built; an
option raises each cap."""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow import bounds
from mgflow.cli import main
from mgflow.dynamics.builder import build_model
from mgflow.errors import CaseError
from mgflow.periodic import run
from mgflow.scan import run as scan_run

PSS_3DG = (CASES / "pss_3dg.yaml").read_text(encoding="utf-8")
LAB = str(CASES / "lab_3dg.yaml")


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def figure(text: str, unit: str) -> float:
    """The estimate a refusal names: '... makes N <unit>, more than ...'."""
    found = re.search(rf"makes ([0-9.e+]+) {re.escape(unit)}", text)
    assert found, text
    return float(found[1])


@pytest.fixture
def no_build(monkeypatch):
    """A refusal must come before the period map is built: building it fails the test."""

    def refuse(*args, **kwargs):
        raise AssertionError("the period map was built")

    monkeypatch.setattr(run, "build_period_functions", refuse)


def pss_case(tmp_path, converter: str = "m_f: 21", text: str = PSS_3DG) -> str:
    path = tmp_path / "case.yaml"
    path.write_text(text.replace("m_f: 21}", converter + "}"), encoding="utf-8")
    return str(path)


@settings(max_examples=200, deadline=None)
@given(st.floats(0, 1e30, allow_nan=False), st.integers(1, 10**12))
def test_a_cap_refuses_exactly_above_it(estimate, cap):
    refused = False
    try:
        bounds.SWEEP_POINTS.check(estimate, "--x", "less", cap)
    except CaseError as error:
        refused = True
        assert f"more than --max-points {cap}" in str(error) and "or raise --max-points" in str(error)
    assert refused == (estimate > cap)


def _states(path: str) -> int:
    return build_model(mgflow.load_case(path), stationary=True).n_x


@pytest.mark.parametrize(
    ("converter", "m_f", "key"),
    [
        ("m_f: 1000000", 10**6, "converter.m_f"),
        ("m_f: 1000000000000000", 10**15, "converter.m_f"),
        ("f_carrier_hz: 1.0e12", 2 * 10**10, "converter.f_carrier_hz"),
    ],
)
def test_a_carrier_too_fast_is_refused_before_the_build(tmp_path, no_build, converter, m_f, key):
    path = pss_case(tmp_path, converter)
    result = invoke("pss", path)
    assert result.exit_code == 2, result.output
    assert f"dgs[DG1].{key}" in result.output and "--max-state-steps" in result.output
    # a carrier this fast needs no more than its 16 steps_per_carrier: steps x carriers x states
    expected = 16 * m_f * _states(path)
    assert figure(result.output, "state-steps") == pytest.approx(expected, rel=5e-3)


def test_steps_per_carrier_too_many_is_refused_before_the_build(tmp_path, no_build):
    result = invoke("pss", pss_case(tmp_path, "m_f: 21, steps_per_carrier: 1000000"))
    assert result.exit_code == 2, result.output
    assert "dgs[DG1].converter.steps_per_carrier" in result.output and "--max-carrier-steps 2000" in result.output
    assert figure(result.output, "RK4 steps a carrier period") == 1e6


def test_a_tiny_filter_makes_its_lc_resonance_the_step(tmp_path, no_build):
    text = PSS_3DG.replace("l_mh: 1.8, c_uf: 100", "l_mh: 1.0e-6, c_uf: 1.0e-6")
    result = invoke("pss", pss_case(tmp_path, text=text))
    assert result.exit_code == 2, result.output
    assert "--max-carrier-steps" in result.output
    # h |lambda| <= 1/4: the filter's own resonance 1/sqrt(LC) (1e-9 H, 1e-12 F) is the
    # fastest mode, so a carrier period of 1/1050 s needs about 4 T_c / sqrt(LC) steps
    omega_lc = 1.0 / math.sqrt(1e-9 * 1e-12)
    steps = figure(result.output, "RK4 steps a carrier period")
    assert 1.0 <= steps / (4.0 * omega_lc / 1050.0) < 1.1


def test_a_low_base_frequency_stretches_the_carrier_period(tmp_path, no_build):
    """The fastest mode is physical (ohm, henry, farad): it does not move with f*, so the
    steps of a carrier period grow as the period, 50 Hz / 1 mHz = 5e4 times."""
    at_50 = invoke("pss", pss_case(tmp_path), "--max-carrier-steps", 1)
    low = pss_case(tmp_path, text=PSS_3DG.replace("f_hz: 50}", "f_hz: 0.001}"))
    at_1m = invoke("pss", low)
    assert at_50.exit_code == 2 and at_1m.exit_code == 2, at_1m.output
    assert "base.f_hz" in at_1m.output
    ratio = figure(at_1m.output, "RK4 steps a carrier period") / figure(at_50.output, "RK4 steps a carrier period")
    assert ratio == pytest.approx(5e4, rel=0.02)


def test_a_raised_cap_lets_the_map_through(tmp_path):
    case = mgflow.load_case(pss_case(tmp_path, "m_f: 1000000"))
    with pytest.raises(CaseError, match="--max-state-steps"):
        run._base(case, run.MapCaps())
    base = run._base(case, run.MapCaps(state_steps=10**12))
    assert base.bridges.m_f == 10**6


def test_compare_methods_refuses_before_any_method(tmp_path, no_build):
    result = invoke("pss", pss_case(tmp_path, "m_f: 1000000"), "--compare-methods")
    assert result.exit_code == 2 and "--max-state-steps" in result.output


@pytest.mark.parametrize("count", [20_001, 100_000_000, 10**30])
def test_init_cycles_above_the_cap_is_refused(count):
    result = invoke("pss", CASES / "pss_3dg.yaml", "--init", f"cycles:{count}")
    assert result.exit_code == 2, result.output
    assert "--init" in result.output and "--max-cycles 20000" in result.output
    assert figure(result.output, "periods") == pytest.approx(count, rel=5e-3)
    assert run.start_cycles(f"cycles:{count}", max_cycles=10**31) == count


def test_cycles_from_the_flat_start_report_each_period():
    """The start integrates N periods, each reported (the bar on a terminal), from flat."""
    problem = SimpleNamespace(period=lambda x: x * 2.0 + 1.0, angle_states=np.array([0]), within=lambda x: True)
    prep = SimpleNamespace(x_pf=np.zeros(2), x_flat=np.array([0.0, 1.0]), problem=problem)
    seen = []
    _, x, _ = run._start(prep, 3, lambda done, total: seen.append((done, total)))
    assert seen == [(1, 3), (2, 3), (3, 3)]
    # x -> 2x + 1 three times, the angle turned back 2 pi each period
    angle, other = 0.0, 1.0
    for _ in range(3):
        angle, other = 2.0 * angle + 1.0 - 2.0 * math.pi, 2.0 * other + 1.0
    assert x == pytest.approx([angle, other])


@pytest.mark.parametrize("points", [100_000_000, 10**12, 2 * 10**19])
def test_scan_points_above_the_cap_are_refused(points):
    result = invoke("scan", CASES / "pss_3dg.yaml", "--points", points)
    assert result.exit_code == 2, result.output
    assert "--points" in result.output and "--max-entries" in result.output
    nodes = 3 + 3  # three buses and the three units' filter capacitors
    assert figure(result.output, "matrix entries") == pytest.approx(points * nodes**2, rel=5e-3)


def test_a_scan_in_chunks_is_the_scan_at_once(monkeypatch):
    """Each frequency is solved on its own: one at a time gives the stacked answer."""
    case = mgflow.load_case(CASES / "pss_3dg.yaml")
    whole = scan_run.scan(case, points=200, transfer=(("B1", "B3"),))
    monkeypatch.setattr(scan_run, "CHUNK_ENTRIES", 1)
    alone = scan_run.scan(case, points=200, transfer=(("B1", "B3"),))
    np.testing.assert_allclose(alone.z_ohm, whole.z_ohm, rtol=1e-12, atol=0)
    np.testing.assert_allclose(alone.z_transfer_ohm, whole.z_transfer_ohm, rtol=1e-12, atol=0)
    assert [r.f_hz for r in alone.resonances] == pytest.approx([r.f_hz for r in whole.resonances], rel=1e-9)


@pytest.mark.parametrize("step", ["1e-320", "1e-12"])
def test_a_sweep_step_too_fine_is_refused(step):
    result = invoke("sweep", LAB, "--all-loads", "--lambda", f"0:1:{step}")
    assert result.exit_code == 2, result.output
    assert "--lambda" in result.output and "--max-points 100000" in result.output


def test_brute_force_reports_each_period_up_to_its_cap():
    """x -> x / 2: the mismatch after period k is 2^-k, so 1e-3 is reached in ceil(log2 1e3)
    = 10 periods, each reported against the cap's 101."""
    from mgflow.periodic.methods import bf
    from mgflow.periodic.methods.base import Machinery

    problem = SimpleNamespace(
        period=lambda x: x / 2.0,
        residual=lambda x, image: image - x,
        angle_states=np.zeros(0, dtype=np.int64),
        reduction=SimpleNamespace(kept=np.arange(2)),
    )
    seen = []
    machinery = Machinery(problem, np.zeros(0), 1.0, 1, None, None, 100, on_cycle=lambda *a: seen.append(a))
    report = bf.solve(machinery, np.array([1.0, -1.0]), 1e-3, 1)
    assert report.converged
    assert seen == [(k, 101) for k in range(1, math.ceil(math.log2(1e3)) + 1)]
