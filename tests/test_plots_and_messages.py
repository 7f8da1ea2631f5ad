"""What a new user sees (issue 21, section 6): the figures read from their objects, the
compile notice and the cache hit, the decimated waveforms, the time line with the writing,
the scan's warnings once per band and its closed-loop rows near the fundamental explained."""

from __future__ import annotations

import csv
import io
import itertools
import math
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st

import mgflow
from mgflow.cli import main
from mgflow.periodic.result import WAVEFORM_PERIODS, decimated_waveforms
from mgflow.periodic.run import compiled_announced, pss
from mgflow.report import plots
from mgflow.report.progress import Progress
from mgflow.report.text import LOOP_ORDERS, scan_summary
from mgflow.scan.run import scan

CASES = Path(__file__).resolve().parents[1] / "cases"


@pytest.fixture(scope="module")
def switched() -> tuple[mgflow.Case, object]:
    case = mgflow.load_case(CASES / "pss_3dg.yaml")
    return case, pss(case)


@pytest.fixture(autouse=True)
def _closed_figures():
    """The figures a test builds are closed after it (pyplot keeps every one open)."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


def _drawn(fig: object) -> object:
    fig.canvas.draw()  # type: ignore[attr-defined]
    return fig.canvas.get_renderer()  # type: ignore[attr-defined]


def _multipliers_result(mu: list[complex]) -> SimpleNamespace:
    values = np.array(mu)
    stable = bool(np.abs(values).max() < 1.0)
    return SimpleNamespace(multipliers=values, stable=stable, status="stable" if stable else "unstable", method="at")


@pytest.mark.parametrize("mu", [[0.5 + 0.2j, 0.5 - 0.2j, 0.01], [2.5, -1.3 + 0.4j, -1.3 - 0.4j, 0.9]])
def test_floquet_plane_is_square_with_the_unit_circle_and_all_multipliers_in_view(mu: list[complex]) -> None:
    fig = plots.floquet_figure(_multipliers_result(mu))
    plane, moduli = fig.axes
    assert len(fig.axes) == 2
    assert plane.get_aspect() == 1.0
    circles = [
        line
        for line in plane.get_lines()
        if np.allclose(np.hypot(line.get_xdata(), line.get_ydata()), 1.0, atol=1e-12) and len(line.get_xdata()) > 100
    ]
    assert circles, "no unit circle drawn"
    for low, high in (plane.get_xlim(), plane.get_ylim()):
        assert low <= -1.0 and high >= 1.0
    for m in mu:
        assert plane.get_xlim()[0] < complex(m).real < plane.get_xlim()[1]
        assert plane.get_ylim()[0] < complex(m).imag < plane.get_ylim()[1]
    assert moduli.get_yscale() == "linear"
    assert sorted(moduli.get_lines()[0].get_ydata(), reverse=True) == sorted(np.abs(mu), reverse=True)
    at_one = [line for line in moduli.get_lines() if np.all(np.asarray(line.get_ydata()) == 1.0)]
    assert at_one, "no stability line at |mu| = 1"
    renderer = _drawn(fig)
    assert not plane.get_tightbbox(renderer).overlaps(moduli.get_tightbbox(renderer))


def test_currents_have_a_panel_per_unit_and_the_legend_outside_the_data(switched) -> None:
    case, result = switched
    fig = plots.pss_figures(result)["currents.png"]
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title(loc="left") for ax in shown] == [dg["id"] for dg in case.dgs]
    for ax, dg in zip(shown, case.dgs, strict=True):
        ia = ax.get_lines()[0].get_ydata()
        np.testing.assert_array_equal(ia, result.waveforms[f"{dg['id']}.ia_pu"])
    renderer = _drawn(fig)
    (legend,) = fig.legends
    box = legend.get_window_extent(renderer)
    assert not any(box.overlaps(ax.get_window_extent(renderer)) for ax in shown)


def test_spectrum_is_one_map_of_every_node_by_the_orders_that_carry_something(switched) -> None:
    _, result = switched
    fig = plots.pss_figures(result)["spectrum.png"]
    heat = fig.axes[0]
    assert len(fig.axes) == 2  # the map and its colour bar
    rows = list(result.harmonics)
    assert [t.get_text() for t in heat.get_yticklabels()] == [row["id"] for row in rows]
    amplitudes = np.array([row["amplitudes_pu"] for row in rows])
    expected = [1] + [order for order in range(2, amplitudes.shape[1] + 1) if amplitudes[:, order - 1].max() >= 1e-5]
    labels = heat.get_xticklabels()
    assert [int(t.get_text()) for t in labels] == expected
    m_f = result.m_f
    band = {*range(m_f - 2, m_f + 3), *range(2 * m_f - 1, 2 * m_f + 2)}
    orange = {int(t.get_text()) for t in labels if t.get_color() == "tab:orange"}
    assert orange == band & set(expected)


def test_sweep_voltages_carry_the_case_limits_and_the_frequency_its_deviation_in_mhz() -> None:
    from mgflow.studies.sweep_study import run_sweep_study

    path = CASES / "lab_3dg.yaml"
    raw = yaml.safe_load(path.read_text())
    limits = sorted({float(b[k]) for b in raw["buses"] for k in ("vmin_pu", "vmax_pu") if k in b})
    assert limits, "the case gives its buses limits"
    case = mgflow.load_case(path)
    study = run_sweep_study(case, [0.0, 0.5, 1.0], None)
    buses = [b["id"] for b in raw["buses"]]
    figures = plots.sweep_figures(case, study.main, buses)
    ax = figures["sweep_voltages.png"].axes[0]
    flat = sorted(
        float(line.get_ydata()[0])
        for line in ax.get_lines()
        if np.ptp(line.get_ydata()) == 0 and line.get_label()[0] == "_"
    )
    assert flat == pytest.approx(limits, abs=0)
    (line,) = figures["sweep_frequency.png"].axes[0].get_lines()
    f_nom = float(raw["base"]["f_hz"])
    expected = [(p.result.frequency_hz - f_nom) * 1e3 for p in study.main]
    np.testing.assert_allclose(line.get_ydata(), expected, rtol=0, atol=1e-9)
    assert "mHz" in figures["sweep_frequency.png"].axes[0].get_ylabel()


def test_simulation_frequency_in_mhz_from_nominal() -> None:
    t = np.linspace(0.0, 1.0, 11)
    f = 50.0 + 2e-3 * np.sin(t)
    columns = {"time_s": t, "frequency_hz": f}
    figures = plots.simulation_figures(columns, [], [], [], 50.0)
    (line,) = figures["frequency.png"].axes[0].get_lines()
    np.testing.assert_allclose(line.get_ydata(), (f - 50.0) * 1e3, rtol=0, atol=1e-9)


def test_profile_inputs_legend_names_each_element() -> None:
    case = mgflow.load_case(CASES / "lab_3dg.yaml")
    inputs = ["V2.p_kw", "V2.q_kvar", "DG1.s_max_kva", "DG2.s_max_kva"]
    rows = [{"step": str(k), **{c: 1.0 + k for c in inputs}} for k in range(3)]
    figures = plots.input_figures(case, SimpleNamespace(rows=rows, inputs=inputs))
    legends = {name: [t.get_text() for t in fig.axes[0].get_legend().get_texts()] for name, fig in figures.items()}
    assert legends == {
        "inputs_kW.png": ["load V2 (p_kw)"],
        "inputs_kvar.png": ["load V2 (q_kvar)"],
        "inputs_kVA.png": ["unit DG1 (s_max_kva)", "unit DG2 (s_max_kva)"],
    }


@pytest.mark.parametrize(
    ("name", "units", "loads", "said", "unsaid"),
    [
        ("resonance_3dg.yaml", "passive", "admittance", ["passive units", "shaded: switching bands"], ["closed-loop"]),
        ("resonance_3dg.yaml", "closed-loop", None, ["closed-loop units", "dashed: negative sequence"], ["passive"]),
        ("hierarchical_12bus.yaml", "passive", None, ["passive units", "no converter"], ["shaded", "dashed"]),
    ],
)
def test_scan_title_says_what_was_run_and_its_peaks_are_labelled(name, units, loads, said, unsaid) -> None:
    case = mgflow.load_case(CASES / name)
    result = scan(case, points=300, units=units, power_loads=loads)
    fig = plots.scan_figure(result)
    title = fig.axes[0].get_title()
    assert all(s in title for s in said) and not any(s in title for s in unsaid), title
    labels = sorted(float(t.get_text().removesuffix(" Hz")) for t in fig.axes[0].texts)
    parallel = [r for r in result.resonances if r.kind == "parallel"]
    highest = max(parallel, key=lambda r: r.z_ohm)
    assert round(highest.f_hz) in labels
    # every label is one of the parallel resonances, and no two lie within the labels' spacing
    assert all(any(abs(f - r.f_hz) <= 0.5 for r in parallel) for f in labels)
    assert all(b / a > plots.PEAK_SPACING * 0.999 for a, b in itertools.pairwise(labels))


def test_scan_warns_once_per_band_naming_every_unit_and_each_resonance_once() -> None:
    case = mgflow.load_case(CASES / "resonance_3dg.yaml")
    result = scan(case, points=500)
    lines = [line for line in scan_summary(result, "x").splitlines() if line.startswith("WARNING")]
    bands = sorted({w.band_order for w in result.warnings})
    assert len(result.warnings) > len(bands) == len(lines)  # several units share each band
    for band, line in zip(bands, lines, strict=True):
        units = {w.unit for w in result.warnings if w.band_order == band}
        assert line.endswith(f"switching band {band} of {', '.join(sorted(units))}")
        for w in result.warnings:
            if w.band_order == band:
                assert line.count(f"{w.bus} {w.f_hz:.1f} Hz") == 1


def test_closed_loop_rows_below_order_two_are_marked_and_explained() -> None:
    case = mgflow.load_case(CASES / "resonance_3dg.yaml")
    for units in ("closed-loop", "passive"):
        result = scan(case, points=300, units=units)
        text = scan_summary(result, "x").splitlines()
        rows = [line.split() for line in text[3:] if line.split()[:1] and line.split()[0] in result.buses]
        for row, r in zip(rows, result.resonances, strict=True):
            assert (row[2] == "loops") == (units == "closed-loop" and r.f_hz / result.f_nominal_hz < LOOP_ORDERS)
        assert any(line.startswith("loops: rows below order 2") for line in text) == (units == "closed-loop")


def test_compile_notice_on_a_fresh_cache_then_the_cache_hit(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("MGFLOW_CACHE_DIR", str(tmp_path))
    x = ca.SX.sym("x")
    function = ca.Function(f"probe_{tmp_path.name.replace('-', '_')}", [x], [x * x + 1])
    compiled, _ = compiled_announced([function])
    first = capsys.readouterr().err
    assert first == f"compiling the period map (once per case, cached in {tmp_path / 'compiled'})\n"
    assert float(compiled[function.name()](3.0)) == 10.0
    compiled_announced([function])
    second = capsys.readouterr().err
    assert second == f"the period map: compiled on an earlier run, loaded from the cache in {tmp_path / 'compiled'}\n"


def test_the_notice_spins_on_a_terminal_and_ends_its_line() -> None:
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    stream = Terminal()
    progress = Progress("compiling x", stream)
    progress.start()
    progress.stop()
    text = stream.getvalue()
    assert text.startswith("\rcompiling x |") and text.endswith(" s\x1b[K\n") and text.count("\n") == 1
    piped = io.StringIO()
    quiet = Progress("compiling x", piped)
    quiet.start()
    quiet.stop()
    assert piped.getvalue() == "compiling x\n"


def _rows(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as handle:
        reader = csv.reader(handle)
        header = next(reader)
        return header, np.array([[float(v) for v in row] for row in reader])


def test_pss_cli_says_the_cache_decimates_the_waveforms_and_times_the_writing(switched, tmp_path) -> None:
    _, result = switched
    code = 5 if result.stable is False else 0
    runner = CliRunner()
    runs = {}
    for rows in ("decimated", "full"):
        out = tmp_path / rows
        runs[rows] = runner.invoke(main, ["pss", str(CASES / "pss_3dg.yaml"), "--out", str(out), "--waveforms", rows])
        assert runs[rows].exit_code == code, runs[rows].output
    # the module's own run compiled (or found) the map: both runs load it
    assert "the period map: compiled on an earlier run, loaded from the cache in" in runs["full"].stderr
    assert "compiling" not in runs["full"].stderr
    assert runs["full"].stderr.count("period map") == 1  # piped: one line
    header, full = _rows(tmp_path / "full" / "waveforms.csv")
    assert header == list(result.waveforms)
    assert full.shape[0] == WAVEFORM_PERIODS * result.steps_per_period + 1
    for k, name in enumerate(header):
        np.testing.assert_allclose(full[:, k], result.waveforms[name], rtol=1e-9, atol=1e-12)
    _, decimated = _rows(tmp_path / "decimated" / "waveforms.csv")
    raw = yaml.safe_load((CASES / "pss_3dg.yaml").read_text())
    (m_f,) = {dg["converter"]["m_f"] for dg in raw["dgs"]}
    per_period = max(200, 10 * m_f)  # the documented rule, from the case's own carrier
    assert decimated.shape[0] == WAVEFORM_PERIODS * per_period + 1
    at = {t: i for i, t in enumerate(full[:, 0])}
    assert all(t in at for t in decimated[:, 0])  # a subset of the step ends, never interpolated
    np.testing.assert_array_equal(decimated, full[[at[t] for t in decimated[:, 0]]])
    gaps = np.diff(decimated[:per_period, 0])
    assert gaps.max() < 3.0 * result.period_s / per_period  # spread over the period
    last = runs["full"].stdout.strip().splitlines()[-1]
    assert last.startswith("time: ") and "writing " in last and "from the command's start" in last
    phases = [float(v) for v in _numbers_before_s(last)]
    assert phases[-1] >= sum(phases[:-1]) - 1e-3  # the wall time includes every phase and the writing


def _numbers_before_s(line: str) -> list[str]:
    words = line.replace(",", " ").replace(";", " ").split()
    return [words[k - 1] for k, w in enumerate(words) if w == "s" and _is_number(words[k - 1])]


def _is_number(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def test_the_rows_below_order_two_come_from_the_loops_not_the_network() -> None:
    """What the note says, on resonance_3dg: the passive network (the same filters, lines and
    loads, no controls) has no resonance below order 2, the closed-loop model several."""
    case = mgflow.load_case(CASES / "resonance_3dg.yaml")
    low = {}
    for units in ("passive", "closed-loop"):
        result = scan(case, points=300, units=units, power_loads="admittance")
        low[units] = [r for r in result.resonances if r.f_hz / result.f_nominal_hz < LOOP_ORDERS]
    assert not low["passive"] and low["closed-loop"]


@given(steps=st.integers(1, 4000), samples=st.integers(1, 3000))
def test_decimation_keeps_that_many_step_ends_a_period_the_same_in_each(steps: int, samples: int) -> None:
    t = np.arange(WAVEFORM_PERIODS * steps + 1, dtype=float)
    kept = decimated_waveforms({"time_s": t, "x": -t}, samples)
    rows = kept["time_s"].astype(int)
    per_period = min(steps, samples)
    assert len(rows) == WAVEFORM_PERIODS * per_period + 1 and rows[-1] == WAVEFORM_PERIODS * steps
    assert np.all(np.diff(rows) > 0) and np.array_equal(kept["x"], -kept["time_s"])
    first = rows[:per_period]
    for k in range(1, WAVEFORM_PERIODS):
        np.testing.assert_array_equal(rows[k * per_period : (k + 1) * per_period], first + k * steps)
    assert np.diff(np.append(first, steps)).max() <= -(-steps // per_period) + 1  # spread evenly
