"""The voltage profile of a feeder solved in phase coordinates (``mgflow solve FEEDER.dss
--plot``): each line's conductors as segments from its first bus to its second, |V| in p.u. of
each node's base against the distance from the source, one colour per phase, as OpenDSS's
``plot profile`` draws it; dashed, the 0.95 and 1.05 p.u. of ANSI C84.1 range A."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mgflow.report.output import OutputDir
from mgflow.report.plots import _figure, _finish_axes, _write_png
from mgflow.unbalanced.result import UnbalancedResult

PHASE_COLOURS = {"a": "C0", "b": "C1", "c": "C2", "n": "C7"}
LIMITS_PU = (0.95, 1.05)
MARKED_SEGMENTS = 1000  # above this many, the nodes' markers would hide the lines


def profile_figure(result: UnbalancedResult) -> Any:
    rows: Sequence[dict[str, Any]] = result.solution["profile"].records()
    fig, ax = _figure(
        f"Voltage profile of {result.case_name} (dashed: {LIMITS_PU[0]:g} and {LIMITS_PU[1]:g} p.u.)",
        "|V| (p.u. of the node's base)",
        "distance from the nearest grid-forming unit (km)"
        if result.solution["units"].records()
        else "distance from the source (km)",
    )
    style = "-o" if len(rows) <= MARKED_SEGMENTS else "-"
    phases = sorted({r["phase"] for r in rows}, key=lambda p: (p not in PHASE_COLOURS, p))
    for k, phase in enumerate(phases):
        colour = PHASE_COLOURS.get(phase, f"C{3 + k % 7}")
        xs: list[float] = []
        ys: list[float] = []
        for r in rows:
            if r["phase"] == phase:  # one polyline per phase, each segment apart (NaN between)
                xs += [r["distance_from_km"], r["distance_to_km"], float("nan")]
                ys += [r["v_from_pu"], r["v_to_pu"], float("nan")]
        ax.plot(xs, ys, style, color=colour, ms=2.5, lw=1.2, label=f"phase {phase}")
    for value in LIMITS_PU:
        ax.axhline(value, color="grey", linestyle="--", linewidth=0.9)
    _finish_axes(fig, ax, None)
    return fig


def plot_feeder_profile(result: UnbalancedResult, out: OutputDir) -> Path:
    """voltage_profile.png in ``out``."""
    return _write_png(profile_figure(result), out, "voltage_profile.png")
