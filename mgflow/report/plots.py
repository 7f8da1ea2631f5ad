"""PNG figures a report would carry: an EOPF profile against its baseline (thesis Fig.
3.8/3.9), hierarchical-minus-droop sweep differences (Fig. 2.13/2.14), P-V curves."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mgflow.case.model import Case
from mgflow.opf.run import ProfileRun
from mgflow.report.output import OutputDir
from mgflow.studies.continuation import Loadability
from mgflow.studies.sweep import SweepPoint, difference_row


def _figure(title: str, ylabel: str, xlabel: str = "step") -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    if labels is not None:
        step = max(1, len(labels) // 12)
        ax.set_xticks(range(0, len(labels), step), labels[::step], rotation=45, ha="right")
    entries = len(ax.get_legend_handles_labels()[1])
    if entries > 1:
        # beside the axes, never over the data
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), ncol=1 + entries // 18, borderaxespad=0)
    fig.tight_layout()
    return _write_png(fig, out, name)


def _write_png(fig: Any, out: OutputDir, name: str) -> Path:
    import matplotlib.pyplot as plt

    path = out.write(name, lambda handle: fig.savefig(handle, format="png"), "wb")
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
    by_unit: dict[str, list[str]] = {}
    for column in run.inputs:
        by_unit.setdefault(_unit_of(column), []).append(column)
    for unit, columns in by_unit.items():
        fig, ax = _figure(f"Profile inputs in {unit}", unit)
        for k, column in enumerate(columns):
            ax.plot(x, _series(rows, column), **_style(k), label=column)
        name = "inputs.png" if len(by_unit) == 1 else f"inputs_{unit.replace('.', '')}.png"
        written.append(_save(fig, ax, labels, out, name))
    fig, ax = _figure("System efficiency of the units", "sum P_out / sum P_in")
    ax.plot(x, _series(rows, "system_efficiency"), "-o", ms=3, label="EOPF")
    ax.plot(x, _series(rows, "baseline.system_efficiency"), "--", label="conventional droop")
    written.append(_save(fig, ax, labels, out, "system_efficiency.png"))
    return written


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


def plot_sweep(points: Sequence[SweepPoint], buses: Sequence[str], out: OutputDir) -> list[Path]:
    """|V| of the chosen buses and the frequency against the loading factor."""
    converged = [p for p in points if p.result is not None]
    lam = [p.lam for p in converged]
    fig, ax = _figure("Bus voltages along the sweep", "|V| (p.u.)", "lambda")
    for k, bus in enumerate(buses):
        ax.plot(lam, [p.result.buses[bus]["v_pu"] for p in converged if p.result], **_style(k), label=bus)
    written = [_save(fig, ax, None, out, "sweep_voltages.png")]
    fig, ax = _figure("Frequency along the sweep", "f (Hz)", "lambda")
    ax.plot(lam, [p.result.frequency_hz for p in converged if p.result], color="C0", label="frequency")
    ax.ticklabel_format(axis="y", useOffset=False)
    written.append(_save(fig, ax, None, out, "sweep_frequency.png"))
    return written


def plot_pv(limit: Loadability, buses: Sequence[str], node_ids: Sequence[str], out: OutputDir) -> Path:
    """P-V curves through the nose point."""
    fig, ax = _figure(f"P-V curves, loadability limit lambda_max = {limit.lambda_max:.4f}", "|V| (p.u.)", "lambda")
    curve = limit.curve
    for k, bus in enumerate(buses):
        index = list(node_ids).index(bus)
        ax.plot(curve.lam, [s.vm_pu[index] for s in curve.states], **_style(k), label=bus)
    ax.axvline(limit.lambda_max, color="grey", linestyle=":", label="nose")
    return _save(fig, ax, None, out, "pv_curves.png")


def plot_simulation(
    columns: dict[str, Any],
    buses: Sequence[str],
    units: Sequence[str],
    out: OutputDir,
    events: Sequence[tuple[float, str]] = (),
) -> list[Path]:
    """Frequency, bus voltages and unit P and Q against time (thesis Fig. 1.5), with a
    dotted line at every event."""
    t = columns["time_s"]
    figures = (
        ("frequency", "System frequency", "f (Hz)", [("frequency_hz", "f")]),
        ("voltages", "Bus voltages", "|V| (p.u.)", [(f"{b}.v_pu", b) for b in buses]),
        ("units_p", "Active power of the units", "P (kW)", [(f"{u}.p_kw", u) for u in units]),
        ("units_q", "Reactive power of the units", "Q (kvar)", [(f"{u}.q_kvar", u) for u in units]),
    )
    written = []
    for name, title, unit, series in figures:
        fig, ax = _figure(title, unit, "time (s)")
        for k, (column, label) in enumerate(series):
            ax.plot(t, columns[column], **_style(k), label=label)
        ax.ticklabel_format(axis="y", useOffset=False)
        for when, what in events:
            ax.axvline(when, color="grey", linestyle=":", linewidth=0.8)
            ax.annotate(what, (when, 1.0), xycoords=("data", "axes fraction"), fontsize=6, rotation=90,
                        va="top", ha="right", color="grey")  # fmt: skip
        written.append(_save(fig, ax, None, out, f"{name}.png"))
    return written


def plot_eigenvalues(eigenvalues: Any, title: str, out: OutputDir, zoom_count: int = 12) -> Path:
    """The eigenvalues in the complex plane: all of them (symmetric-log real axis) and a
    zoom on the rightmost ``zoom_count`` and the least damped oscillatory pair, with the
    5 % damping lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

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
    """Thesis Fig. 4.2 and 4.3 and what goes with them: three cycles of the first unit's
    output currents, the Floquet multipliers in the unit circle, each node's voltage
    spectrum with the m_f +- 2 and 2 m_f +- 1 bands marked, the Newton mismatch history."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    written = []
    waves = result.waveforms
    unit = next(iter(result.units.ids), None)
    fig, ax = plt.subplots(figsize=(9, 4), dpi=120)
    if unit is not None:
        for phase in "abc":
            ax.plot(waves["time_s"] * 1e3, waves[f"{unit}.i{phase}_pu"], lw=0.8, label=f"i_{phase}")
    ax.set(xlabel="time (ms)", ylabel="p.u.", title=f"{unit}: output currents over three periods")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    written.append(out.write("currents.png", lambda h: fig.savefig(h, format="png", bbox_inches="tight"), "wb"))
    plt.close(fig)

    # The plane shows where the multipliers lie; the moduli on a log axis stay readable when
    # one is 60 and the rest crowd the unit circle.
    fig, (ax, bars) = plt.subplots(1, 2, figsize=(9.5, 4.5), dpi=120)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
    ax.plot(circle.real, circle.imag, "k-", lw=0.6)
    mu = result.multipliers
    color = "tab:red" if result.stable is False else "tab:blue"
    ax.scatter(mu.real, mu.imag, marker="x", color=color)
    title = (
        f"{len(mu)} largest Floquet multipliers" if len(mu) else f"no Floquet multipliers: {result.method} forms no Phi"
    )
    ax.set(xlabel="Re mu", ylabel="Im mu", title=title, aspect="equal")
    ax.grid(alpha=0.3)
    bars.semilogy(np.arange(1, len(mu) + 1), np.abs(mu), "x", color=color)
    bars.axhline(1.0, color="k", lw=0.6)
    bars.set(xlabel="rank", ylabel="|mu|", title="moduli (stable below the line)")
    bars.grid(alpha=0.3, which="both")
    written.append(out.write("floquet.png", lambda h: fig.savefig(h, format="png", bbox_inches="tight"), "wb"))
    plt.close(fig)

    rows = list(result.harmonics)
    fig, axes = plt.subplots(len(rows), 1, figsize=(9, 1.6 * len(rows) + 1), dpi=110, sharex=True, squeeze=False)
    orders = np.arange(1, len(rows[0]["amplitudes_pu"]) + 1) if rows else np.zeros(0)
    for ax, row in zip(axes[:, 0], rows, strict=True):
        ax.bar(orders, row["amplitudes_pu"], width=0.6)
        for centre, half in ((result.m_f, 2), (2 * result.m_f, 1)):
            ax.axvspan(centre - half - 0.5, centre + half + 0.5, color="tab:orange", alpha=0.15)
        ax.set_yscale("log")
        ax.set_ylim(1e-6, 2)
        ax.set_ylabel(row["id"], rotation=0, ha="right")
    axes[-1, 0].set_xlabel("harmonic order (shaded: m_f +- 2 and 2 m_f +- 1)")
    axes[0, 0].set_title("phase-a voltage spectrum, p.u.")
    written.append(out.write("spectrum.png", lambda h: fig.savefig(h, format="png", bbox_inches="tight"), "wb"))
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    ax.semilogy(range(len(result.mismatch_history)), result.mismatch_history, "o-" if result.method != "bf" else "-")
    step = "cycle" if result.method == "bf" else "Newton iteration"
    ax.set(xlabel=step, ylabel="max |P(x0) - x0| (p.u.)", title=f"periodic steady state: {result.method}")
    ax.grid(alpha=0.3, which="both")
    written.append(out.write("convergence.png", lambda h: fig.savefig(h, format="png", bbox_inches="tight"), "wb"))
    plt.close(fig)
    return written


def plot_methods(comparison: Any, out: OutputDir) -> list[Path]:
    """methods.png: each method's mismatch against its time (thesis Tables 2.1-2.2 and
    4.2-4.4 as one picture), a marker at each iteration (brute force a line of cycles)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    """impedance.png: |Z(f)| and phase per bus on log axes, the resonances marked and the
    switching bands shaded (thesis Fig. 1.14, 1.18)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (mag, phase) = plt.subplots(2, 1, figsize=(9, 6.5), dpi=120, sharex=True)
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
    what = "passive units" if result.z_negative_ohm is None else "closed-loop units; dashed: negative sequence"
    mag.set(
        ylabel=f"|Z| ({'p.u.' if result.z_unit == 'pu' else 'ohm'})",
        title=f"{result.case_name}: driving-point impedances\n{what} (shaded: switching bands)",
    )
    phase.set(xlabel="frequency (Hz)", ylabel="phase (deg)")
    for ax in (mag, phase):
        ax.grid(alpha=0.3, which="both")
    mag.legend(fontsize=7, ncol=2)
    written = [out.write("impedance.png", lambda h: fig.savefig(h, format="png", bbox_inches="tight"), "wb")]
    plt.close(fig)
    return written
