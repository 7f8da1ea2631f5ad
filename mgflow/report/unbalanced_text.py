"""The text report of an unbalanced power flow: convergence, regulators, the buses most
unbalanced and the extreme node voltages."""

from __future__ import annotations

from mgflow.unbalanced.result import UnbalancedResult

SHOWN = 10  # rows of the unbalance and extreme-voltage lists


def unbalanced_summary(result: UnbalancedResult, source: str) -> str:
    nodes = result.solution["nodes"].records()
    buses = [b for b in result.solution["buses"].records() if b["vuf_pct"] is not None]
    lines = [
        f"mgflow solve: {result.case_name} ({source}), phase coordinates",
        f"converged in {result.iterations} Newton iterations, {result.control_iterations} control iteration(s); "
        f"max mismatch {result.mismatch_pu:.2e} p.u.; {len(nodes)} nodes, f = {result.frequency_hz:g} Hz",
    ]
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
    lines += [f"warning: {w}" for w in result.warnings]
    lines += [f"note: {n}" for n in result.notes]
    return "\n".join(lines)
