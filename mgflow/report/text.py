"""The readable summary that ``mgflow solve`` prints."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

from mgflow.pf.result import PowerFlowResult


def table(headers: Sequence[str], rows: Iterable[Sequence[Any]], formats: Sequence[str]) -> str:
    """A plain aligned text table; text left-aligned, numbers right-aligned."""
    cells = [[_cell(value, fmt) for value, fmt in zip(row, formats, strict=True)] for row in rows]
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(headers)]
    left = [fmt == "s" for fmt in formats]

    def line(values: Sequence[str]) -> str:
        return "  ".join(
            v.ljust(w) if lf else v.rjust(w) for v, w, lf in zip(values, widths, left, strict=True)
        ).rstrip()

    return "\n".join([line(headers), line(["-" * w for w in widths]), *(line(r) for r in cells)])


def _cell(value: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return format(value, fmt)


def summary(result: PowerFlowResult, source: str) -> str:
    history = result.mismatch_history
    parts = [
        f"mgflow solve: {result.case_name or source} ({source})",
        f"converged in {result.iterations} iterations, final mismatch {history[-1]:.3e} p.u. "
        f"(tolerance {result.tolerance:g})",
        "",
        table(["iteration", "max mismatch p.u."], enumerate(history), ["d", ".3e"]),
        "",
        f"frequency  {result.frequency_hz:.6f} Hz",
        "",
        table(
            ["bus", "|V| p.u.", "angle deg", "|V| kV"],
            ((b["id"], b["v_pu"], b["angle_deg"], b["v_kv"]) for b in result.buses),
            ["s", ".6f", ".6f", ".4f"],
        ),
    ]
    if result.dgs:
        parts += [
            "",
            table(
                ["unit", "control", "P kW", "Q kvar", "S kVA", "loading %"],
                ((d["id"], d["control"], d["p_kw"], d["q_kvar"], d["s_kva"], d["loading_pct"]) for d in result.dgs),
                ["s", "s", ".4f", ".4f", ".4f", ".1f"],
            ),
        ]
    if result.sources:
        parts += [
            "",
            table(
                ["source", "kind", "bus", "P kW", "Q kvar"],
                ((s["id"], s["kind"], s["bus"], s["p_kw"], s["q_kvar"]) for s in result.sources),
                ["s", "s", "s", ".4f", ".4f"],
            ),
        ]
    if result.lines and len(result.lines) <= 200:
        parts += [
            "",
            table(
                ["line", "from", "to", "P from kW", "Q from kvar", "P to kW", "Q to kvar", "loss kW"],
                (
                    (
                        ln["id"],
                        ln["from"],
                        ln["to"],
                        ln["p_from_kw"],
                        ln["q_from_kvar"],
                        ln["p_to_kw"],
                        ln["q_to_kvar"],
                        ln["loss_kw"],
                    )
                    for ln in result.lines
                ),
                ["s", "s", "s", ".4f", ".4f", ".4f", ".4f", ".4f"],
            ),
        ]
    elif result.lines:
        parts += ["", f"({len(result.lines)} lines: see --json or --out for the flows)"]
    totals = result.totals
    parts += [
        "",
        f"generation {totals['generation_kw']:.4f} kW, loads {totals['load_kw']:.4f} kW, "
        f"losses {totals['loss_kw']:.4f} kW (lines and feeders)"
        + (f", shunts {totals['shunt_kw']:.4f} kW" if totals["shunt_kw"] else ""),
    ]
    if result.secondary is not None:
        sec = result.secondary
        u_v = ", ".join(f"{bus} {value:.6f}" for bus, value in sec["u_v"].items()) or "none"
        parts += [f"secondary control: u_w {sec['u_w']:.6f} rad/s (at {sec['frequency_bus']}); u_v p.u.: {u_v}"]
    if result.warnings:
        parts += ["", "warnings:", *(f"  {w}" for w in result.warnings)]
    return "\n".join(parts)
