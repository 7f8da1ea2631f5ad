"""PNG figures a report would carry: an EOPF profile against its baseline (thesis Fig.
3.8/3.9), hierarchical-minus-droop sweep differences (Fig. 2.13/2.14), P-V curves."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mgflow.case.model import Case
from mgflow.opf.run import ProfileRun, pcc_buses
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


def _save(fig: Any, ax: Any, labels: list[str] | None, path: Path) -> Path:
    if labels is not None:
        step = max(1, len(labels) // 12)
        ax.set_xticks(range(0, len(labels), step), labels[::step], rotation=45, ha="right")
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def plot_profile(case: Case, run: ProfileRun, directory: Path) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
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
            color = f"C{k}"
            ax.plot(x, _series(rows, f"{dg}.{key}"), "-o", ms=3, color=color, label=f"{dg} EOPF")
            ax.plot(x, _series(rows, f"baseline.{dg}.{key}"), "--", color=color, label=f"{dg} droop")
        written.append(_save(fig, ax, labels, directory / f"units_{key}.png"))
    fig, ax = _figure("PCC voltages: EOPF (solid) and conventional droop (dashed)", "|V| (p.u.)")
    for k, bus in enumerate(pcc_buses(case)):
        ax.plot(x, _series(rows, f"{bus}.v_pu"), "-o", ms=3, color=f"C{k}", label=f"{bus} EOPF")
        ax.plot(x, _series(rows, f"baseline.{bus}.v_pu"), "--", color=f"C{k}", label=f"{bus} droop")
    written.append(_save(fig, ax, labels, directory / "pcc_voltages.png"))
    fig, ax = _figure("Profile inputs", "kW, kvar, kVA")
    for k, column in enumerate(run.inputs):
        ax.plot(x, _series(rows, column), "-", color=f"C{k}", label=column)
    written.append(_save(fig, ax, labels, directory / "inputs.png"))
    fig, ax = _figure("System efficiency of the units", "sum P_out / sum P_in")
    ax.plot(x, _series(rows, "system_efficiency"), "-o", ms=3, label="EOPF")
    ax.plot(x, _series(rows, "baseline.system_efficiency"), "--", label="conventional droop")
    written.append(_save(fig, ax, labels, directory / "system_efficiency.png"))
    return written


def plot_comparison(hier: Sequence[SweepPoint], droop: Sequence[SweepPoint], directory: Path) -> list[Path]:
    """Hierarchical minus droop along a sweep: |V|, angle, P and Q (thesis Fig. 2.13/2.14)."""
    directory.mkdir(parents=True, exist_ok=True)
    rows = [difference_row(a, b) for a, b in zip(hier, droop, strict=True)]
    lam = [r["lambda"] for r in rows]
    first = next((p.result for p in hier if p.result is not None), None)
    if first is None:
        return []
    written = []
    figures = (
        ("v_pu", "|V| hierarchical - |V| droop", "p.u.", [b["id"] for b in first.buses]),
        ("angle_deg", "angle hierarchical - angle droop", "deg", [b["id"] for b in first.buses]),
        ("p_kw", "P hierarchical - P droop", "kW", [d["id"] for d in first.dgs]),
        ("q_kvar", "Q hierarchical - Q droop", "kvar", [d["id"] for d in first.dgs]),
    )
    for key, title, unit, elements in figures:
        fig, ax = _figure(title, unit, "lambda")
        for k, element in enumerate(elements):
            ax.plot(lam, _series(rows, f"{element}.{key}.diff"), color=f"C{k % 10}", label=element)
        written.append(_save(fig, ax, None, directory / f"compare_{key}.png"))
    return written


def plot_pv(limit: Loadability, buses: Sequence[str], node_ids: Sequence[str], directory: Path) -> Path:
    """P-V curves through the nose point."""
    directory.mkdir(parents=True, exist_ok=True)
    fig, ax = _figure(f"P-V curves, loadability limit lambda_max = {limit.lambda_max:.4f}", "|V| (p.u.)", "lambda")
    curve = limit.curve
    for k, bus in enumerate(buses):
        index = list(node_ids).index(bus)
        ax.plot(curve.lam, [s.vm_pu[index] for s in curve.states], "-", color=f"C{k % 10}", label=bus)
    ax.axvline(limit.lambda_max, color="grey", linestyle=":", label="nose")
    return _save(fig, ax, None, directory / "pv_curves.png")


def plot_simulation(columns: dict[str, Any], buses: Sequence[str], units: Sequence[str], directory: Path) -> list[Path]:
    """Frequency, bus voltages and unit P and Q against time (thesis Fig. 1.5)."""
    directory.mkdir(parents=True, exist_ok=True)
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
            ax.plot(t, columns[column], color=f"C{k % 10}", label=label)
        written.append(_save(fig, ax, None, directory / f"{name}.png"))
    return written


def plot_eigenvalues(eigenvalues: Any, title: str, path: Path, zoom_count: int = 12) -> Path:
    """The eigenvalues in the complex plane: all of them (symmetric-log real axis) and the
    rightmost ``zoom_count`` with the 5 % damping lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), dpi=120)
    unstable = eigenvalues.real >= 0.0
    right = np.sort(eigenvalues.real)[::-1][: min(zoom_count, len(eigenvalues))]
    left_edge = 1.3 * float(min(right.min(), -1e-3))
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
    fig.savefig(path)
    plt.close(fig)
    return path
