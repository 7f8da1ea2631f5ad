"""The text report of an unbalanced power flow: convergence, the power balance, regulators,
the buses most unbalanced, the extreme node voltages, the elements losing most and the largest
neutral and earth currents."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence

from mgflow.unbalanced.result import UnbalancedResult

SHOWN = 10  # rows of the unbalance, losses and neutral-current lists
PHASES = ("a", "b", "c")


def _balance(totals: Mapping[str, float]) -> str:
    island = "unit_p_kw" in totals
    units = f"units {totals['unit_p_kw']:.2f} kW {totals['unit_q_kvar']:.2f} kvar; " if island else ""
    sourced = not island or totals["source_p_kw"] != 0.0 or totals["source_q_kvar"] != 0.0
    sources = f"sources {totals['source_p_kw']:.2f} kW {totals['source_q_kvar']:.2f} kvar; " if sourced else ""
    return (
        units + sources + f"loads {totals['load_p_kw']:.2f} kW {totals['load_q_kvar']:.2f} kvar; "
        f"losses {totals['loss_kw']:.2f} kW {totals['loss_kvar']:.2f} kvar; "
        f"shunts {totals['shunt_q_kvar']:.2f} kvar"
    )


def _frequencies(result: UnbalancedResult, decimals: int | None = None) -> str:
    """The frequency, or each island's where the circuit has several."""

    def shown(f: float) -> str:
        return f"{f:g} Hz" if decimals is None else f"{f:.{decimals}f} Hz"

    if not result.islands:
        return shown(result.frequency_hz)
    return ", ".join(f"{shown(i['frequency_hz'])} (island {i['island']})" for i in result.islands)


def _table(title: str, header: Sequence[str], align: str, rows: Sequence[Sequence[str]]) -> list[str]:
    """A titled table, each column as wide as its widest entry, aligned by ``align`` (< or >)."""
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(f"{c:{a}{w}}" for c, a, w in zip(cells, align, widths, strict=True)).rstrip()

    return ["", title, line(header), line(["-" * w for w in widths]), *(line(r) for r in rows)]


def _flow_sections(result: UnbalancedResult) -> list[str]:
    losses = sorted((r for r in result.solution["losses"].records() if r["role"] == "series"),
                    key=lambda r: -r["loss_kw"])[:SHOWN]  # fmt: skip
    lines = []
    if losses:
        lines += _table(
            "largest losses",
            ("element", "loss kW", "loss kvar"),
            "<>>",
            [(r["id"], f"{r['loss_kw']:.3f}", f"{r['loss_kvar']:.3f}") for r in losses],
        )
    currents = result.solution["currents"].records()
    phases = Counter((r["element"], r["terminal"]) for r in currents if r["phase"] in PHASES)
    # a single-phase element's return carries its phase current: only a multi-phase terminal's
    # neutral tells of unbalance
    neutral = [r for r in currents if r["phase"] not in PHASES and phases[r["element"], r["terminal"]] > 1]
    neutral = sorted((r for r in neutral if r["i_a"] > 0.0), key=lambda r: -r["i_a"])[:SHOWN]
    if neutral:
        lines += _table(
            "largest neutral and earth currents of multi-phase terminals",
            ("element", "terminal", "bus", "conductor", "|I| A"),
            "<><<>",
            [(r["element"], str(r["terminal"]), r["bus"], r["phase"], f"{r['i_a']:.3f}") for r in neutral],
        )
    return lines


def unbalanced_summary(result: UnbalancedResult, source: str) -> str:
    nodes = result.solution["nodes"].records()
    buses = [b for b in result.solution["buses"].records() if b["vuf_pct"] is not None]
    lines = [
        f"mgflow solve: {result.case_name} ({source}), phase coordinates",
        f"converged in {result.iterations} Newton iterations, {result.control_iterations} control iteration(s); "
        f"max mismatch {result.mismatch_pu:.2e} p.u.; {len(nodes)} nodes, f = {_frequencies(result)}",
        _balance(result.totals),
    ]
    units = result.solution["units"].records()
    if units:
        lines += _table(
            f"grid-forming units at {_frequencies(result, 4)}: total and sequence powers, sequence currents",
            ("unit", "bus", "P kW", "Q kvar", "P2 kW", "Q2 kvar", "|I1| A", "|I2| A", "|I0| A", "V2 p.u."),
            "<<>>>>>>>>",
            [(u["id"], u["bus"], f"{u['p_kw']:.2f}", f"{u['q_kvar']:.2f}", f"{u['p2_kw']:.3f}", f"{u['q2_kvar']:.3f}",
              f"{u['i1_a']:.2f}", f"{u['i2_a']:.2f}", f"{u['i0_a']:.2f}", f"{u['v2_pu']:.4f}") for u in units],
        )  # fmt: skip
    regulators = result.solution["regulators"].records()
    if regulators:
        lines += [
            "",
            "regulator  transformer  tap p.u.  V regulated (V)",
            "---------  -----------  --------  ---------------",
        ]
        lines += [
            f"{r['id']:<9}  {r['transformer']:<11}  {r['tap_pu']:8.5f}  {r['v_regulated_v']:15.3f}" for r in regulators
        ]
    if buses:
        worst = sorted(buses, key=lambda b: -b["vuf_pct"])[:SHOWN]
        width = max(3, *(len(b["id"]) for b in worst))
        lines += ["", f"most unbalanced buses (VUF, limit {result.vuf_limit_pct:g} %)"]
        lines += [f"{'bus':<{width}}  |V1| p.u.  VUF %", f"{'-' * width}  ---------  -----"]
        lines += [f"{b['id']:<{width}}  {b['v_pu']:9.5f}  {b['vuf_pct']:5.2f}" for b in worst]
    ordered = sorted(nodes, key=lambda n: n["v_pu"])
    phase_nodes = [n for n in ordered if n["phase"] in ("a", "b", "c")]
    if phase_nodes:
        low, high = phase_nodes[0], phase_nodes[-1]
        lines += ["", f"lowest node {low['id']} {low['v_pu']:.5f} p.u., highest {high['id']} {high['v_pu']:.5f} p.u."]
    lines += _flow_sections(result)
    lines += [f"warning: {w}" for w in result.warnings]
    lines += [f"note: {n}" for n in result.notes]
    return "\n".join(lines)
