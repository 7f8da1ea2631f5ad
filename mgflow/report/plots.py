"""PNG figures a report would carry: an EOPF profile against its baseline (thesis Fig.
3.8/3.9), hierarchical-minus-droop sweep differences (Fig. 2.13/2.14), P-V curves."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mgflow.case.model import Case
from mgflow.opf.run import ProfileRun
from mgflow.report.output import OutputDir
from mgflow.studies.continuation import Loadability
from mgflow.studies.sweep import SweepPoint, difference_row
from mgflow.studies.sweep_study import SweepStudy


def _pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend (no display needed), imported when first drawn:
    the power flow's import path stays light."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _figure(title: str, ylabel: str, xlabel: str = "step") -> Any:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4), dpi=120)
    ax.set_title(title)
    ax.set_ylabel(ylabel)
    ax.set_xlabel(xlabel)
    ax.grid(True, alpha=0.3)
    return fig, ax


def _series(rows: Sequence[dict[str, Any]], column: str) -> list[Any]:
    return [row.get(column) if row.get(column) is not None else float("nan") for row in rows]


def _style(k: int) -> dict[str, Any]:
    """The k-th line's colour and dash: ten colours, then the next dash, so that no two
    of up to forty lines look alike."""
    return {"color": f"C{k % 10}", "linestyle": ("-", "--", ":", "-.")[(k // 10) % 4]}


def _save(fig: Any, ax: Any, labels: list[str] | None, out: OutputDir, name: str) -> Path:
    _finish_axes(fig, ax, labels)
    return _write_png(fig, out, name)


def _finish_axes(fig: Any, ax: Any, labels: list[str] | None) -> None:
    """Step labels on the x axis and every line named in a legend beside the axes, never
    over the data (one line too: the legend says what it is)."""
    if labels is not None:
        step = max(1, len(labels) // 12)
        ax.set_xticks(range(0, len(labels), step), labels[::step], rotation=45, ha="right")
    entries = len(ax.get_legend_handles_labels()[1])
    if entries:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), ncol=1 + entries // 18, borderaxespad=0)
    fig.tight_layout()


def _write_all(figures: dict[str, Any], out: OutputDir) -> list[Path]:
    return [_write_png(fig, out, name) for name, fig in figures.items()]


def _write_png(fig: Any, out: OutputDir, name: str) -> Path:
    plt = _pyplot()
    path = out.write(name, lambda handle: fig.savefig(handle, format="png", bbox_inches="tight"), "wb")
    plt.close(fig)
    return path


def plot_profile(case: Case, run: ProfileRun, out: OutputDir) -> list[Path]:
    rows = run.rows
    labels = [str(r["step"]) for r in rows]
    x = range(len(rows))
    units = [dg["id"] for dg in case.dgs]
    written = []
    for key, title, unit in (
        ("p_kw", "Active power per unit", "P (kW)"),
        ("q_kvar", "Reactive power per unit", "Q (kvar)"),
        ("efficiency", "Inverter efficiency per unit", "efficiency"),
    ):
        fig, ax = _figure(f"{title}: EOPF (solid) and conventional droop (dashed)", unit)
        for k, dg in enumerate(units):
            color = f"C{k % 10}"
            ax.plot(x, _series(rows, f"{dg}.{key}"), "-o", ms=3, color=color, label=f"{dg} EOPF")
            ax.plot(x, _series(rows, f"baseline.{dg}.{key}"), "--", color=color, label=f"{dg} droop")
        written.append(_save(fig, ax, labels, out, f"units_{key}.png"))
    fig, ax = _figure("PCC voltages: EOPF (solid) and conventional droop (dashed)", "|V| (p.u.)")
    for k, bus in enumerate(case.opf_settings["pcc"]):
        ax.plot(x, _series(rows, f"{bus}.v_pu"), "-o", ms=3, color=f"C{k % 10}", label=f"{bus} EOPF")
        ax.plot(x, _series(rows, f"baseline.{bus}.v_pu"), "--", color=f"C{k % 10}", label=f"{bus} droop")
    written.append(_save(fig, ax, labels, out, "pcc_voltages.png"))
    written += _write_all(input_figures(case, run), out)
    fig, ax = _figure("System efficiency of the units", "sum P_out / sum P_in")
    ax.plot(x, _series(rows, "system_efficiency"), "-o", ms=3, label="EOPF")
    ax.plot(x, _series(rows, "baseline.system_efficiency"), "--", label="conventional droop")
    written.append(_save(fig, ax, labels, out, "system_efficiency.png"))
    return written


def input_figures(case: Case, run: ProfileRun) -> dict[str, Any]:
    """inputs_<unit>.png (inputs.png where every column has one unit): the profile's
    columns of each unit against the step, each line named by its element and key."""
    rows = run.rows
    labels = [str(r["step"]) for r in rows]
    x = range(len(rows))
    by_unit: dict[str, list[str]] = {}
    for column in run.inputs:
        by_unit.setdefault(_unit_of(column), []).append(column)
    kinds = _element_kinds(case)
    figures = {}
    for unit, columns in by_unit.items():
        fig, ax = _figure(f"Profile inputs in {unit}", unit)
        for k, column in enumerate(columns):
            ax.plot(x, _series(rows, column), **_style(k), label=_input_label(column, kinds))
        _finish_axes(fig, ax, labels)
        figures["inputs.png" if len(by_unit) == 1 else f"inputs_{unit.replace('.', '')}.png"] = fig
    return figures


def _element_kinds(case: Case) -> dict[str, str]:
    """What each element id of the case is (load, unit, bus, ...), as a legend names it."""
    tables = (("buses", "bus"), ("lines", "line"), ("loads", "load"), ("dgs", "unit"))
    return {str(row["id"]): kind for table, kind in tables for row in getattr(case, table, ())}


def _input_label(column: str, kinds: dict[str, str]) -> str:
    """``V2.p_kw`` -> ``load V2 (p_kw)``: what the column sets, of which element."""
    element, _, key = column.rpartition(".")
    kind = kinds.get(element)
    return f"{kind} {element} ({key})" if kind else column


_UNITS = {"kw": "kW", "kvar": "kvar", "kva": "kVA", "ohm": "ohm", "mh": "mH", "uf": "uF", "pu": "p.u."}


def _unit_of(column: str) -> str:
    """The unit a column's key names (``V2.p_kw`` -> kW), as the case format writes keys."""
    suffix = column.rsplit(".", 1)[-1].rsplit("_", 1)[-1].lower()
    return _UNITS.get(suffix, suffix)


def plot_comparison(hier: Sequence[SweepPoint], droop: Sequence[SweepPoint], out: OutputDir) -> list[Path]:
    """Hierarchical minus droop along a sweep: |V|, angle, P and Q (thesis Fig. 2.13/2.14).
    The two cases have different angle references (the secondary control's angle0 and
    the first droop unit), so angles are compared relative to the first bus."""
    rows = [difference_row(a, b) for a, b in zip(hier, droop, strict=True)]
    lam = [r["lambda"] for r in rows]
    first = next((p.result for p in hier if p.result is not None), None)
    if first is None:
        return []
    written = []
    figures = (
        ("v_pu", "|V| hierarchical - |V| droop", "p.u.", [b["id"] for b in first.buses]),
        (
            "angle_deg",
            "angle hierarchical - angle droop, relative to the first bus",
            "deg",
            [b["id"] for b in first.buses],
        ),
        ("p_kw", "P hierarchical - P droop", "kW", [d["id"] for d in first.dgs]),
        ("q_kvar", "Q hierarchical - Q droop", "kvar", [d["id"] for d in first.dgs]),
    )
    reference = first.buses.ids[0]
    for key, title, unit, elements in figures:
        fig, ax = _figure(title, unit, "lambda")
        offset = _series(rows, f"{reference}.{key}.diff") if key == "angle_deg" else [0.0] * len(rows)
        for k, element in enumerate(elements):
            values = [v - o for v, o in zip(_series(rows, f"{element}.{key}.diff"), offset, strict=True)]
            ax.plot(lam, values, **_style(k), label=element)
        written.append(_save(fig, ax, None, out, f"compare_{key}.png"))
    return written


def plot_sweep(case: Case, points: Sequence[SweepPoint], buses: Sequence[str], out: OutputDir) -> list[Path]:
    return _write_all(sweep_figures(case, points, buses), out)


def sweep_figures(case: Case, points: Sequence[SweepPoint], buses: Sequence[str]) -> dict[str, Any]:
    """|V| of the chosen buses against the loading factor, with the case's vmin_pu and
    vmax_pu of those buses as dashed lines, and the frequency's deviation from nominal in mHz."""
    converged = [p for p in points if p.result is not None]
    lam = [p.lam for p in converged]
    fig, ax = _figure("Bus voltages along the sweep (dashed: the buses' vmin_pu, vmax_pu)", "|V| (p.u.)", "lambda")
    for k, bus in enumerate(buses):
        ax.plot(lam, [p.result.buses[bus]["v_pu"] for p in converged if p.result], **_style(k), label=bus)
    for value in voltage_limits(case, buses):
        ax.axhline(value, color="grey", linestyle="--", linewidth=0.9)
    _finish_axes(fig, ax, None)
    figures = {"sweep_voltages.png": fig}
    f_nom_hz = case.omega_nom_rad_s / (2.0 * math.pi)
    fig, ax = _figure(f"Frequency along the sweep, from {f_nom_hz:g} Hz", "f - f* (mHz)", "lambda")
    deviation = [_mhz(p.result.frequency_hz, f_nom_hz) for p in converged if p.result]
    ax.plot(lam, deviation, color="C0", label="frequency deviation")
    _finish_axes(fig, ax, None)
    figures["sweep_frequency.png"] = fig
    return figures


def voltage_limits(case: Case, buses: Sequence[str]) -> list[float]:
    """The distinct vmin_pu and vmax_pu the case gives the buses, sorted."""
    chosen = set(buses)
    values = {
        float(bus[key])
        for bus in case.buses
        if bus["id"] in chosen
        for key in ("vmin_pu", "vmax_pu")
        if bus.get(key) is not None and not math.isnan(float(bus[key]))
    }
    return sorted(values)


def _mhz(f_hz: Any, f_nom_hz: float) -> Any:
    """The deviation from nominal in mHz: a droop grid's 50 Hz +- 0.2 Hz reads as itself, not
    as an offset axis of 49.99... ."""
    return (f_hz - f_nom_hz) * 1e3


def plot_sweep_study(study: SweepStudy, buses: Sequence[str], out: OutputDir) -> list[Path]:
    """mgflow sweep's figures: the sweep of ``buses``; against droop where compared; the
    P-V curves of ``buses`` where the loadability limit was found."""
    written = plot_sweep(study.case, study.main, buses, out)
    if "droop" in study.points:
        written += plot_comparison(study.points["hierarchical"], study.points["droop"], out)
    if study.limit is not None:
        written.append(plot_pv(study.case, study.limit, buses, [b["id"] for b in study.case.buses], out))
    return written


def plot_pv(case: Case, limit: Loadability, buses: Sequence[str], node_ids: Sequence[str], out: OutputDir) -> Path:
    (path,) = _write_all({"pv_curves.png": pv_figure(case, limit, buses, node_ids)}, out)
    return path


def pv_figure(case: Case, limit: Loadability, buses: Sequence[str], node_ids: Sequence[str]) -> Any:
    """P-V curves through the nose point, with the buses' vmin_pu and vmax_pu dashed."""
    fig, ax = _figure(
        f"P-V curves, loadability limit lambda_max = {limit.lambda_max:.4f} (dashed: vmin_pu, vmax_pu)",
        "|V| (p.u.)",
        "lambda",
    )
    curve = limit.curve
    for k, bus in enumerate(buses):
        index = list(node_ids).index(bus)
        ax.plot(curve.lam, [s.vm_pu[index] for s in curve.states], **_style(k), label=bus)
    ax.axvline(limit.lambda_max, color="grey", linestyle=":", label="nose")
    for value in voltage_limits(case, buses):
        ax.axhline(value, color="grey", linestyle="--", linewidth=0.9)
    _finish_axes(fig, ax, None)
    return fig


def plot_simulation(
    columns: dict[str, Any],
    buses: Sequence[str],
    units: Sequence[str],
    out: OutputDir,
    events: Sequence[tuple[float, str]],
    f_nom_hz: float,
) -> list[Path]:
    return _write_all(simulation_figures(columns, buses, units, events, f_nom_hz), out)


def simulation_figures(
    columns: dict[str, Any],
    buses: Sequence[str],
    units: Sequence[str],
    events: Sequence[tuple[float, str]],
    f_nom_hz: float,
) -> dict[str, Any]:
    """The frequency's deviation from ``f_nom_hz`` in mHz, bus voltages and unit P and Q
    against time (thesis Fig. 1.5), with a dotted line at every event."""
    import numpy as np

    t = columns["time_s"]
    figures = (
        (
            "frequency",
            f"System frequency, from {f_nom_hz:g} Hz",
            "f - f* (mHz)",
            [(_mhz(np.asarray(columns["frequency_hz"], dtype=float), f_nom_hz), "frequency deviation")],
        ),
        ("voltages", "Bus voltages", "|V| (p.u.)", [(columns[f"{b}.v_pu"], b) for b in buses]),
        ("units_p", "Active power of the units", "P (kW)", [(columns[f"{u}.p_kw"], u) for u in units]),
        ("units_q", "Reactive power of the units", "Q (kvar)", [(columns[f"{u}.q_kvar"], u) for u in units]),
    )
    written = {}
    for name, title, unit, series in figures:
        fig, ax = _figure(title, unit, "time (s)")
        for k, (values, label) in enumerate(series):
            ax.plot(t, values, **_style(k), label=label)
        ax.ticklabel_format(axis="y", useOffset=False)
        for when, what in events:
            ax.axvline(when, color="grey", linestyle=":", linewidth=0.8)
            ax.annotate(what, (when, 1.0), xycoords=("data", "axes fraction"), fontsize=6, rotation=90,
                        va="top", ha="right", color="grey")  # fmt: skip
        _finish_axes(fig, ax, None)
        written[f"{name}.png"] = fig
    return written


def plot_eigenvalues(eigenvalues: Any, title: str, out: OutputDir, zoom_count: int = 12) -> Path:
    """The eigenvalues in the complex plane: all of them (symmetric-log real axis) and a
    zoom on the rightmost ``zoom_count`` and the least damped oscillatory pair, with the
    5 % damping lines."""
    import numpy as np

    plt = _pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), dpi=120)
    unstable = eigenvalues.real >= 0.0
    right = np.sort(eigenvalues.real)[::-1][: min(zoom_count, len(eigenvalues))]
    left_edge = 1.3 * float(min(right.min(), -1e-3))
    oscillatory = np.abs(eigenvalues.imag) > 1e-6
    if oscillatory.any():
        damping = -eigenvalues.real[oscillatory] / np.abs(eigenvalues[oscillatory])
        least = eigenvalues[oscillatory][int(np.argmin(damping))]
        left_edge = min(left_edge, 1.3 * float(min(least.real, -1e-3)))
    for ax, zoom in zip(axes, (False, True), strict=True):
        shown = eigenvalues.real >= left_edge if zoom else np.ones(len(eigenvalues), dtype=bool)
        ax.scatter(
            eigenvalues.real[shown & ~unstable], eigenvalues.imag[shown & ~unstable], s=14, marker="x", label="stable"
        )
        if (shown & unstable).any():
            ax.scatter(
                eigenvalues.real[shown & unstable],
                eigenvalues.imag[shown & unstable],
                s=30,
                color="red",
                marker="x",
                label="unstable",
            )
        ax.axvline(0.0, color="grey", linewidth=0.8)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("real part (1/s)")
        ax.set_ylabel("imaginary part (rad/s)")
        if zoom:
            reach = float(max(np.abs(eigenvalues.imag[shown]).max(initial=0.0), 1.0))
            slope = (1.0 - 0.05**2) ** 0.5 / 0.05  # |imag| / -real on the 5 % damping line
            ax.plot([-reach / slope, 0.0, -reach / slope], [-reach, 0.0, reach], ":", color="grey", label="5 % damping")
            ax.set_xlim(left_edge, max(0.1 * -left_edge, 1.2 * float(eigenvalues.real.max())))
            ax.set_title(f"the {int(shown.sum())} rightmost")
        else:
            ax.set_xscale("symlog", linthresh=10.0)
            ax.set_xlim(right=max(10.0, 2.0 * float(eigenvalues.real.max())))
            ax.set_title("all")
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return _write_png(fig, out, "eigenvalues.png")


def plot_pss(result: Any, out: OutputDir) -> list[Path]:
    """Thesis Fig. 4.2 and 4.3 and what goes with them: currents.png, floquet.png,
    spectrum.png, convergence.png (``pss_figures``)."""
    return _write_all(pss_figures(result), out)


def pss_figures(result: Any) -> dict[str, Any]:
    """Every unit's output currents over the waveforms' three periods, the Floquet
    multipliers in the unit circle and their moduli, one heat map of every node's voltage
    harmonics with the switching bands outlined, the Newton mismatch history."""
    plt = _pyplot()
    figures = {
        "currents.png": _currents_figure(result),
        "floquet.png": floquet_figure(result),
        "spectrum.png": _spectrum_figure(result),
    }
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    ax.semilogy(range(len(result.mismatch_history)), result.mismatch_history, "o-" if result.method != "bf" else "-")
    step = "cycle" if result.method == "bf" else "Newton iteration"
    ax.set(xlabel=step, ylabel="max |P(x0) - x0| (p.u.)", title=f"periodic steady state: {result.method}")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    figures["convergence.png"] = fig
    return figures


def _currents_figure(result: Any) -> Any:
    """A panel per unit (its three phases; three panels a row beyond four units), the
    phases' legend beside the panels, outside the data."""
    plt = _pyplot()
    units = list(result.units.ids)
    waves = result.waveforms
    cols = 1 if len(units) <= 4 else 3
    grid_rows = max(1, -(-len(units) // cols))
    fig, axes = plt.subplots(
        grid_rows,
        cols,
        figsize=(9 if cols == 1 else 14, 1.6 * grid_rows + 1),
        dpi=110,
        sharex=True,
        squeeze=False,
        layout="constrained",
    )
    panels = list(axes.ravel())
    for ax, unit in zip(panels, units, strict=False):
        for phase in "abc":
            ax.plot(waves["time_s"] * 1e3, waves[f"{unit}.i{phase}_pu"], lw=0.7, label=f"i_{phase}")
        ax.set_title(unit, fontsize=9, loc="left")
        ax.set_ylabel("p.u.")
        ax.grid(alpha=0.3)
    for ax in panels[len(units) :]:
        ax.set_visible(False)
    for ax in axes[-1, :]:
        ax.set_xlabel("time (ms)")
    fig.suptitle("output currents of every unit over three periods")
    if units:
        fig.legend(*panels[0].get_legend_handles_labels(), loc="outside right upper", fontsize=8)
    return fig


def floquet_figure(result: Any) -> Any:
    """The multipliers in the plane at equal scales, the unit circle whole in view, and
    their moduli by rank on a linear axis with the stability line at 1."""
    import numpy as np

    plt = _pyplot()
    fig, (plane, moduli) = plt.subplots(1, 2, figsize=(11, 4.8), dpi=120, layout="constrained")
    mu = np.asarray(result.multipliers)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
    plane.plot(circle.real, circle.imag, "k-", lw=0.6, label="unit circle")
    color = "tab:red" if result.status == "unstable" else "tab:blue"
    plane.scatter(mu.real, mu.imag, marker="x", color=color)
    reach = 1.1 * max(1.0, float(np.abs(mu).max(initial=0.0)))
    plane.set_xlim(-reach, reach)
    plane.set_ylim(-reach, reach)
    plane.set_aspect("equal", adjustable="box")
    title = (
        f"{len(mu)} largest Floquet multipliers" if len(mu) else f"no Floquet multipliers: {result.method} forms no Phi"
    )
    plane.set(xlabel="Re mu", ylabel="Im mu", title=title)
    plane.grid(alpha=0.3)
    moduli.plot(np.arange(1, len(mu) + 1), np.abs(mu), "x", color=color)
    moduli.axhline(1.0, color="k", lw=0.6)
    moduli.set(xlabel="rank", ylabel="|mu|", title="moduli (stable below the line)")
    moduli.grid(alpha=0.3)
    return fig


SPECTRUM_FLOOR_PU = 1e-5  # an order is shown where some node's amplitude reaches this


def _spectrum_figure(result: Any) -> Any:
    """Nodes by harmonic order, the amplitude's colour on a log scale: one map for any number
    of nodes (pss_9dg's 27 made a strip of 27 bar charts), over the orders where some node
    reaches SPECTRUM_FLOOR_PU (m_f = 200 leaves some 400 orders of nothing between its
    bands); a white line where orders are skipped, the switching bands' orders in orange."""
    import numpy as np
    from matplotlib.colors import LogNorm

    plt = _pyplot()
    rows = list(result.harmonics)
    amplitudes = np.array([row["amplitudes_pu"] for row in rows]) if rows else np.zeros((0, 1))
    orders = np.arange(1, amplitudes.shape[1] + 1)
    shown = spectrum_orders(amplitudes)
    fig, ax = plt.subplots(
        figsize=(max(6.0, 2.5 + 0.18 * len(shown)), 1.6 + 0.28 * max(1, len(rows))), dpi=110, layout="constrained"
    )
    if rows:
        image = ax.pcolormesh(
            np.arange(len(shown) + 1) - 0.5,
            np.arange(len(rows) + 1) - 0.5,
            np.clip(amplitudes[:, shown], 1e-6, None),
            norm=LogNorm(vmin=1e-6, vmax=max(1.0, float(amplitudes.max()))),
            cmap="viridis",
        )
        fig.colorbar(image, ax=ax, label="|V_h| phase a (p.u.)", pad=0.01)
        ax.set_yticks(range(len(rows)), [row["id"] for row in rows], fontsize=7)
        ax.invert_yaxis()
    ax.set_xticks(range(len(shown)), [str(orders[k]) for k in shown], fontsize=7, rotation=90)
    for k in range(1, len(shown)):
        if shown[k] - shown[k - 1] > 1:
            ax.axvline(k - 0.5, color="white", lw=2)
    bands = switching_bands(result.carrier_m_f)
    for label, k in zip(ax.get_xticklabels(), shown, strict=True):
        if any(low <= orders[k] <= high for low, high in bands):
            label.set_color("tab:orange")
    said = "orange: the switching bands m_f +- 2 and 2 m_f +- 1" if bands else "nothing switches"
    ax.set(
        xlabel=f"harmonic order ({said}; white line: orders below {SPECTRUM_FLOOR_PU:g} p.u. left out)",
        title="phase-a voltage spectrum of every node",
    )
    return fig


def spectrum_orders(amplitudes: Any) -> Any:
    """The columns (order - 1) where some node reaches SPECTRUM_FLOOR_PU, the fundamental always."""
    import numpy as np

    if amplitudes.shape[0] == 0:
        return np.zeros(0, dtype=int)
    reached = amplitudes.max(axis=0) >= SPECTRUM_FLOOR_PU
    reached[0] = True
    return np.flatnonzero(reached)


def switching_bands(m_f: Any) -> list[tuple[int, int]]:
    """The orders m_f +- 2 and 2 m_f +- 1 (lowest, highest), none without a carrier."""
    if not m_f:
        return []
    return [(m_f - 2, m_f + 2), (2 * m_f - 1, 2 * m_f + 1)]


def plot_methods(comparison: Any, out: OutputDir) -> list[Path]:
    """methods.png: each method's mismatch against its time (thesis Tables 2.1-2.2 and
    4.2-4.4 as one picture), a marker at each iteration (brute force a line of cycles)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 5), dpi=120)
    for run in comparison.runs:
        if not run.times_s:
            continue
        style = "-" if run.method == "bf" else "o-"
        label = run.method if run.converged else f"{run.method} (did not converge)"
        ax.loglog([max(t, 1e-4) for t in run.times_s], run.mismatch_history, style, ms=4, label=label)
    ax.axhline(comparison.tol, color="k", lw=0.6, ls="--")
    ax.set(
        xlabel="time since the method's start (s)",
        ylabel="max |P(x0) - x0| (p.u.)",
        title=f"{comparison.case_name}: mismatch against time, start {comparison.init}",
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    written = [out.write("methods.png", lambda h: fig.savefig(h, format="png", bbox_inches="tight"), "wb")]
    plt.close(fig)
    return written


def plot_scan(result: Any, out: OutputDir) -> list[Path]:
    return _write_all({"impedance.png": scan_figure(result)}, out)


LABELLED_PEAKS = 8  # the highest distinct parallel resonances named on impedance.png
PEAK_SPACING = 1.25  # frequency ratio between two labelled peaks: their labels do not overlap


def scan_figure(result: Any) -> Any:
    """impedance.png: |Z(f)| and phase per bus on log axes, the resonances marked, the
    highest peaks labelled with their frequency, the switching bands shaded where a
    converter has them (thesis Fig. 1.14, 1.18); the title says which model was scanned."""
    import numpy as np

    plt = _pyplot()
    fig, (mag, phase) = plt.subplots(2, 1, figsize=(9, 6.5), dpi=120, sharex=True, layout="constrained")
    f1 = result.f_nominal_hz
    shaded = sorted({h for bands in result.bands.values() for _, h in bands})
    for h in shaded:
        for ax in (mag, phase):
            ax.axvspan(h * f1 * (1 - 0.005), h * f1 * (1 + 0.005), color="tab:orange", alpha=0.25, lw=0)
    for k, bus in enumerate(result.buses):
        z = result.z_ohm[:, k]
        if not np.any(z):
            continue
        (line,) = mag.loglog(result.f_hz, np.abs(z), lw=0.9, label=bus)
        phase.semilogx(result.f_hz, np.degrees(np.angle(z)), lw=0.9, color=line.get_color())
        marked = [r for r in result.resonances if r.bus == bus]
        mag.plot([r.f_hz for r in marked], [r.z_ohm for r in marked], "o", ms=3, color=line.get_color())
        if result.z_negative_ohm is not None:
            zn = result.z_negative_ohm[:, k]
            mag.loglog(result.f_hz, np.abs(zn), lw=0.7, ls="--", color=line.get_color())
            phase.semilogx(result.f_hz, np.degrees(np.angle(zn)), lw=0.7, ls="--", color=line.get_color())
    for peak in labelled_peaks(result.resonances):
        mag.annotate(
            f"{peak.f_hz:.0f} Hz",
            (peak.f_hz, peak.z_ohm),
            xytext=(0, 4),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=7,
        )
    low, high = mag.get_ylim()
    mag.set_ylim(low, high * 3.0)  # room above the highest peak for its label
    mag.set(ylabel=f"|Z| ({'p.u.' if result.z_unit == 'pu' else 'ohm'})", title=scan_title(result))
    phase.set(xlabel="frequency (Hz)", ylabel="phase (deg)")
    for ax in (mag, phase):
        ax.grid(alpha=0.3, which="both")
    mag.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    return fig


def scan_title(result: Any) -> str:
    """What was scanned: the units' model, the power loads' law, what the dashes and the
    shading are (each said only where the figure has it)."""
    units = "closed-loop units (the averaged model linearised)" if result.units == "closed-loop" else "passive units"
    loads = "power loads as conj(S)/|V|^2" if result.power_loads == "admittance" else "power loads as series R-L"
    keys = []
    if result.z_negative_ohm is not None:
        keys.append("dashed: negative sequence")
    if any(result.bands.values()):
        keys.append("shaded: switching bands")
    else:
        keys.append("no converter: no switching band")
    return f"{result.case_name}: driving-point impedances, {units}, {loads}\n{'; '.join(keys)}"


def labelled_peaks(resonances: Sequence[Any], count: int = LABELLED_PEAKS) -> list[Any]:
    """The ``count`` highest parallel resonances, the highest of those within PEAK_SPACING
    of each other in frequency (the same resonance seen from several buses, or labels
    that would overlap on the log axis)."""
    chosen: list[Any] = []
    for r in sorted((r for r in resonances if r.kind == "parallel"), key=lambda r: -r.z_ohm):
        if len(chosen) < count and all(abs(math.log(r.f_hz / c.f_hz)) > math.log(PEAK_SPACING) for c in chosen):
            chosen.append(r)
    return chosen
