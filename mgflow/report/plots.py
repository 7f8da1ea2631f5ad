"""PNG figures of an EOPF profile run, like thesis Fig. 3.8/3.9 (EOPF against baseline)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mgflow.case.model import Case
from mgflow.opf.run import ProfileRun, pcc_buses


def _figure(title: str, ylabel: str) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4), dpi=120)
    ax.set_title(title)
    ax.set_ylabel(ylabel)
    ax.set_xlabel("step")
    ax.grid(True, alpha=0.3)
    return fig, ax


def _series(rows: Sequence[dict[str, Any]], column: str) -> list[Any]:
    return [row.get(column) if row.get(column) is not None else float("nan") for row in rows]


def _save(fig: Any, ax: Any, labels: list[str], path: Path) -> Path:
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
