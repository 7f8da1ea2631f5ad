"""``mgflow scan --harmonics`` tells the truth or refuses: each carrier's phase in the
superposition (against the PWM's definition and against ``mgflow pss``'s switched orbit),
overmodulation refused by pss's own rule, carrier ratios whose sidebands reach the
fundamental refused for every command."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from conftest import CASES
from hypothesis import given, settings
from hypothesis import strategies as st
from test_pss_closed_form import HALF_DC, M_F, M, T, exact_pieces, exact_shifted_pieces

import mgflow
from mgflow import devices
from mgflow.cli import main
from mgflow.errors import CaseError
from mgflow.periodic.result import PssResult
from mgflow.periodic.run import prepare
from mgflow.periodic.spectrum import constant_amplitudes
from mgflow.scan.run import scan

SIDEBANDS = np.array([h for _, h in devices.switching_bands(M_F) if (h - M_F * round(h / M_F)) % 3])


def _alpha_phasors(pieces: list[tuple[float, float, complex]]) -> np.ndarray:
    edges = np.array([pieces[0][0]] + [b for _, b, _ in pieces])
    return np.asarray(constant_amplitudes(edges, np.array([v.real for *_, v in pieces]), T, SIDEBANDS))


UNSHIFTED = _alpha_phasors(exact_pieces())


@settings(max_examples=20, deadline=None)
@given(phase=st.floats(0.0, 0.999))
def test_a_late_carrier_turns_each_sideband_by_minus_m_times_its_phase(phase: float) -> None:
    """The PWM of the definition (the legs' pulses about samples taken phase T_c late)
    against the closed form: each sideband of the m-th carrier group is the unshifted one
    turned by e^{-j m 2 pi phase} (the closed form's ratio), its amplitude unchanged."""
    shifted = _alpha_phasors(exact_shifted_pieces(phase))
    for h, before, after in zip(SIDEBANDS, UNSHIFTED, shifted, strict=True):
        late = devices.spwm_sideband_pu(int(h), M_F, M, HALF_DC, 0.0, 2 * math.pi * phase)
        on_time = devices.spwm_sideband_pu(int(h), M_F, M, HALF_DC, 0.0, 0.0)
        assert after / before == pytest.approx(late / on_time, abs=1e-9)
        assert abs(after) == pytest.approx(abs(late), rel=1e-9)


def _pss_3dg(m_f: int = 21, phases: tuple[float, ...] = (0.0, 0.0, 0.0), dg1_v_dc_v: float = 700.0) -> mgflow.Case:
    data = yaml.safe_load((CASES / "pss_3dg.yaml").read_text())
    for dg, phase in zip(data["dgs"], phases, strict=True):
        dg["converter"].update(m_f=m_f, carrier_phase_deg=phase)
    data["dgs"][0]["converter"]["v_dc_v"] = dg1_v_dc_v
    return mgflow.Case.from_dict(data)


def _predicted(case: mgflow.Case) -> mgflow.scan.harmonics.HarmonicPrediction:
    prediction = scan(case, f_min_hz=40.0, f_max_hz=60.0, points=3, harmonics=True, power_loads="admittance")
    assert prediction.harmonics is not None
    return prediction.harmonics


def _ratios(
    case: mgflow.Case, orbit_case: mgflow.Case | None = None, solved: PssResult | None = None
) -> dict[tuple[str, int], float]:
    """Per node and predicted order: the switched orbit's amplitude (of ``orbit_case``,
    default ``case``; ``solved``, the orbit of ``case`` already found, where given) over the
    prediction's for ``case``."""
    switched = solved or mgflow.pss(orbit_case or case, floquet_count=1)
    orbit = {row["id"]: row["amplitudes_pu"] for row in switched.harmonics}
    predicted = _predicted(case)
    return {
        (bus, int(h)): orbit[bus][h - 1] / predicted.amplitude_pu[j, k]
        for k, bus in enumerate(predicted.buses)
        for j, h in enumerate(predicted.orders)
        if h <= len(orbit[bus])
    }


def _assert_within(ratios: dict[tuple[str, int], float], m_f: int, outer_tolerance: float) -> None:
    """m_f +- 2, m_f +- 4 and 2 m_f +- 1 within 5 % (test_scan's bound without phases);
    2 m_f +- 5, the smallest sidebands, within ``outer_tolerance``: there the sampled loops'
    share is largest (10 % at B3 on pss_3dg at m_f = 100 without any phase)."""
    for (_, h), r in ratios.items():
        outer = h in (2 * m_f - 5, 2 * m_f + 5)
        assert abs(r - 1) < (outer_tolerance if outer else 0.05), (h, r)


def test_interleaved_carriers_move_the_prediction_as_the_switched_orbit() -> None:
    """pss_3dg at m_f = 100 with the carriers at 0, 120 and 240 degrees (test_pss's
    interleaved case, so its compiled map is shared) against ``mgflow pss``'s switched
    orbit: the m_f +- 2, +- 4 and 2 m_f +- 1 sidebands at every node within 5 % (measured
    4.3 %), 2 m_f +- 5 within 25 % (measured 20 %); the prediction that ignores the phases
    is off by factors of 3 to 58 at the buses."""
    case = _pss_3dg(100, (0.0, 120.0, 240.0))
    _assert_within(_ratios(case), 100, 0.25)
    blind = _ratios(_pss_3dg(100), orbit_case=case)
    assert max(r for (bus, _), r in blind.items() if bus.startswith("B")) > 3.0


def test_a_droop_islands_carriers_locked_to_their_own_angles_are_predicted(droop_3dg_orbit) -> None:
    """test_pss's switched droop island (m_f = 100, nu = 0.998): each carrier follows its
    own unit's angle, so its phase is m_f times that angle and the sidebands are at
    h nu f*; within 5 % (measured 2.3 %), 2 m_f +- 5 within 15 % (measured 12.4 %). With the
    carriers taken as common (the earlier prediction) B1's 98th was 6.5 times too large."""
    case, orbit = droop_3dg_orbit  # test_pss's from-far tests' reference, solved once a run
    _assert_within(_ratios(case, solved=orbit), 100, 0.15)


def test_overmodulation_is_refused_by_scan_as_by_pss() -> None:
    """One rule (``check_modulation_index``): with DG1's link at 600 V its bridge needs
    |m| > 1; scan --harmonics raises pss's own error (same unit, key, index and voltage
    needed); at the voltage that message names the scan predicts, 1 V below it refuses."""
    low = _pss_3dg(dg1_v_dc_v=600.0)
    with pytest.raises(CaseError) as by_pss:
        prepare(low)
    with pytest.raises(CaseError) as by_scan:
        _predicted(low)
    assert (by_scan.value.row, by_scan.value.key) == (by_pss.value.row, by_pss.value.key) == ("DG1", "converter.v_dc_v")
    assert by_scan.value.message == by_pss.value.message
    needed = float(by_scan.value.message.split("v_dc_v >= ")[1].split(" V")[0])
    assert np.all(np.isfinite(_predicted(_pss_3dg(dg1_v_dc_v=needed)).thd_pct))
    with pytest.raises(CaseError):
        _predicted(_pss_3dg(dg1_v_dc_v=needed - 1.0))


def test_scan_harmonics_on_an_overmodulated_case_exits_2(tmp_path) -> None:
    path = tmp_path / "low.yaml"
    path.write_text((CASES / "pss_3dg.yaml").read_text().replace("v_dc_v: 700", "v_dc_v: 600"))
    result = CliRunner().invoke(main, ["scan", str(path), "--harmonics", "--points", "20"])
    assert result.exit_code == 2 and "overmodulation" in result.output and "converter.v_dc_v" in result.output


@settings(max_examples=30, deadline=None)
@given(m_f=st.integers(1, 60), as_hz=st.booleans())
def test_a_carrier_whose_sidebands_reach_the_fundamental_is_refused_naming_the_bound(m_f: int, as_hz: bool) -> None:
    """Below MIN_M_F (11) m_f - 4 and 2 m_f - 5 reach 1 and below, or two groups fall on one
    order: refused in the case itself (key, value, smallest allowed); from it up, every
    predicted order is above 1 and nearest its own carrier multiple."""
    data = yaml.safe_load((CASES / "pss_3dg.yaml").read_text())
    key = "f_carrier_hz" if as_hz else "m_f"
    for dg in data["dgs"]:
        del dg["converter"]["m_f"]
        dg["converter"][key] = 50.0 * m_f if as_hz else m_f
    if m_f < devices.MIN_M_F:
        with pytest.raises(CaseError) as error:
            mgflow.Case.from_dict(data)
        assert error.value.key == f"converter.{key}"
        smallest = f"{50 * devices.MIN_M_F} Hz" if as_hz else f"{devices.MIN_M_F}"
        assert f"{50 * m_f if as_hz else m_f}" in error.value.message and f"allowed, {smallest}" in error.value.message
        return
    mgflow.Case.from_dict(data)
    bands = devices.switching_bands(m_f)
    assert all(h > 1 and round(h / m_f) == k for k, h in bands)
    assert len({h for _, h in bands}) == len(bands)


@pytest.mark.parametrize("command", [["solve"], ["scan", "--harmonics"], ["pss"], ["modes"]])
def test_every_command_refuses_m_f_5_with_exit_2(tmp_path, command: list[str]) -> None:
    path = tmp_path / "low.yaml"
    path.write_text((CASES / "pss_3dg.yaml").read_text().replace("m_f: 21", "m_f: 5"))
    result = CliRunner().invoke(main, [command[0], str(path), *command[1:]])
    assert result.exit_code == 2
    assert "converter.m_f" in result.output and "smallest carrier allowed, 11" in result.output
