"""The readable summaries the commands print."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from mgflow.case.model import MVA_SIZED_KVA, Case
from mgflow.dynamics.stability import MARGINAL_RATE_PER_S
from mgflow.pf.result import PowerFlowResult

if TYPE_CHECKING:
    from mgflow.dynamics.modes import Modes
    from mgflow.dynamics.simulate import Simulation
    from mgflow.dynamics.validate import Validation
    from mgflow.opf.optimize import OpfResult
    from mgflow.opf.run import ProfileRun
    from mgflow.studies.batch import BatchSummary
    from mgflow.studies.sweep_study import SweepStudy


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
    if fmt.endswith("f") and isinstance(value, float) and abs(value) >= 1e9:
        return format(value, ".4e")  # not 300 digits for a value of 1e308
    return format(value, fmt)


@dataclass(frozen=True)
class PowerUnits:
    """The units a summary gives powers in, chosen from the case's base: MW, Mvar, MVA
    from a 1 MVA base up (a MATPOWER file's), else kW, kvar, kVA."""

    per_kw: float
    p: str
    q: str
    s: str

    @classmethod
    def of(cls, base: Mapping[str, Any]) -> PowerUnits:
        if float(base["s_kva"]) >= MVA_SIZED_KVA:
            return cls(1e-3, "MW", "Mvar", "MVA")
        return cls(1.0, "kW", "kvar", "kVA")

    def __call__(self, value_kw: Any) -> Any:
        return None if value_kw is None else value_kw * self.per_kw


def _frequency_lines(result: PowerFlowResult, base: Mapping[str, Any], units: PowerUnits) -> list[str]:
    nominal = f"(nominal f* {float(base['f_hz']):g} Hz)"
    if not result.islands:
        return [f"frequency  {result.frequency_hz:.6f} Hz {nominal}"]
    return [
        f"{len(result.islands)} islands, each solved as its own synchronous network {nominal}:",
        table(
            ["island", "buses", "first bus", "frequency Hz", "iterations", f"generation {units.p}", f"load {units.p}"],
            (
                (
                    i["island"],
                    i["buses"],
                    i["first_bus"],
                    i["frequency_hz"],
                    i["iterations"],
                    units(i["generation_kw"]),
                    units(i["load_kw"]),
                )
                for i in result.islands
            ),
            ["d", "d", "s", ".6f", "d", ".4f", ".4f"],
        ),
    ]


def summary(result: PowerFlowResult, source: str, base: Mapping[str, Any]) -> str:
    """What ``mgflow solve`` prints: powers in the units of the case's ``base`` size
    (``PowerUnits``), the solved frequency beside the nominal one."""
    u = PowerUnits.of(base)
    history = result.mismatch_history
    parts = [
        f"mgflow solve: {result.case_name or source} ({source})",
        f"{'converged' if result.converged else 'stopped at the rounding floor'} in {result.iterations} iterations, "
        f"final mismatch {history[-1]:.3e} p.u. (tolerance {result.tolerance:g})",
        "",
        table(["iteration", "max mismatch p.u."], enumerate(history), ["d", ".3e"]),
        "",
        *_frequency_lines(result, base, u),
        "",
        table(
            ["bus", "|V| p.u.", "angle deg", "|V| kV"],
            ((b["id"], b["v_pu"], b["angle_deg"], b["v_kv"]) for b in result.buses),
            ["s", ".6f", ".6f", ".4f"],
        ),
    ]
    parts += _unit_and_source_tables(result, u)
    parts += _flow_and_load_tables(result, u)
    parts += _balance_lines(result, u)
    return "\n".join(parts)


def _unit_and_source_tables(result: PowerFlowResult, u: PowerUnits) -> list[str]:
    """The units' and the sources' powers."""
    parts: list[str] = []
    if result.dgs:
        parts += [
            "",
            table(
                ["unit", "control", f"P {u.p}", f"Q {u.q}", f"S {u.s}", "loading %"],
                (
                    (d["id"], d["control"], u(d["p_kw"]), u(d["q_kvar"]), u(d["s_kva"]), d["loading_pct"])
                    for d in result.dgs
                ),
                ["s", "s", ".4f", ".4f", ".4f", ".1f"],
            ),
        ]
    if result.sources:
        parts += [
            "",
            table(
                ["source", "kind", "bus", f"P {u.p}", f"Q {u.q}"],
                ((s["id"], s["kind"], s["bus"], u(s["p_kw"]), u(s["q_kvar"])) for s in result.sources),
                ["s", "s", "s", ".4f", ".4f"],
            ),
        ]
    return parts


def _flow_and_load_tables(result: PowerFlowResult, u: PowerUnits) -> list[str]:
    """The lines' and feeders' flows and the loads' powers; a long list of lines or loads
    is left to --json and --out."""
    parts: list[str] = []
    if result.lines and len(result.lines) <= 200:
        parts += [
            "",
            table(
                ["line", "from", "to", f"P from {u.p}", f"Q from {u.q}", f"P to {u.p}", f"Q to {u.q}", f"loss {u.p}"],
                (
                    (
                        ln["id"],
                        ln["from"],
                        ln["to"],
                        u(ln["p_from_kw"]),
                        u(ln["q_from_kvar"]),
                        u(ln["p_to_kw"]),
                        u(ln["q_to_kvar"]),
                        u(ln["loss_kw"]),
                    )
                    for ln in result.lines
                ),
                ["s", "s", "s", ".4f", ".4f", ".4f", ".4f", ".4f"],
            ),
        ]
    elif result.lines:
        parts += ["", f"({len(result.lines)} lines: see --json or --out for the flows)"]
    if result.feeders:
        parts += [
            "",
            table(
                ["feeder", "from", "to", f"P from {u.p}", f"Q from {u.q}", f"loss {u.p}"],
                (
                    (f["id"], f["from"], f["to"], u(f["p_from_kw"]), u(f["q_from_kvar"]), u(f["loss_kw"]))
                    for f in result.feeders
                ),
                ["s", "s", "s", ".4f", ".4f", ".4f"],
            ),
        ]
    if result.loads and len(result.loads) <= 200:
        parts += [
            "",
            table(
                ["load", "bus", f"P {u.p}", f"Q {u.q}"],
                ((ld["id"], ld["bus"], u(ld["p_kw"]), u(ld["q_kvar"])) for ld in result.loads),
                ["s", "s", ".4f", ".4f"],
            ),
        ]
    elif result.loads:
        parts += ["", f"({len(result.loads)} loads: see --json or --out for what each draws)"]
    return parts


def _balance_lines(result: PowerFlowResult, u: PowerUnits) -> list[str]:
    """Generation against loads and losses, the secondary control's action, the warnings."""
    totals = result.totals
    parts = [
        "",
        f"generation {u(totals['generation_kw']):.4f} {u.p}, loads {u(totals['load_kw']):.4f} {u.p}, "
        f"losses {u(totals['loss_kw']):.4f} {u.p} (lines and feeders)"
        + (f", shunts {u(totals['shunt_kw']):.4f} {u.p}" if totals["shunt_kw"] else ""),
    ]
    if result.secondary is not None:
        sec = result.secondary
        u_v = ", ".join(f"{bus} {value:.6f}" for bus, value in sec["u_v"].items()) or "none"
        parts += [f"secondary control: u_w {sec['u_w']:.6f} rad/s (at {sec['frequency_bus']}); u_v p.u.: {u_v}"]
    if result.warnings:
        parts += ["", "warnings:", *(f"  {w}" for w in result.warnings)]
    return parts


def opf_summary(case: Case, result: OpfResult, row: dict[str, Any], source: str) -> str:
    """One EOPF solve beside the case's own droop settings."""
    solver = result.solver
    parts = [
        f"mgflow opf: {case.name or source} ({source})",
        f"status {result.status}{'' if result.message == result.status else ': ' + result.message} "
        f"(IPOPT {solver['return_status']}, "
        f"{solver['iterations']} iterations, {solver['time_s'] * 1e3:.1f} ms)",
        f"objective {result.objective:.6g} = alpha F_eta {result.f_eta:.6g} kW^2 + beta F_V {result.f_v:.6g}",
        f"frequency {result.frequency_hz:.6f} Hz",
        "",
        table(
            ["unit", "kp rad/s/W", "kq V/var", "V* p.u.", "P kW", "Q kvar", "S kVA", "S max kVA", "eta", "eta droop"],
            (
                (
                    d["id"],
                    d["kp"],
                    d["kq"],
                    d["v_set_pu"],
                    d["p_kw"],
                    d["q_kvar"],
                    d["s_kva"],
                    d["s_max_kva"],
                    d["efficiency"],
                    row.get(f"baseline.{d['id']}.efficiency"),
                )
                for d in result.dgs
            ),
            ["s", ".4e", ".4e", ".5f", ".4f", ".4f", ".4f", ".3f", ".4f", ".4f"],
        ),
        "",
        table(
            ["bus", "|V| p.u.", "angle deg", "|V| droop p.u."],
            ((b["id"], b["v_pu"], b["angle_deg"], row.get(f"baseline.{b['id']}.v_pu")) for b in result.buses),
            ["s", ".6f", ".6f", ".6f"],
        ),
    ]
    if row.get("baseline.system_efficiency") is not None and row.get("system_efficiency") is not None:
        parts += [
            "",
            f"system efficiency {row['system_efficiency']:.4f} "
            f"(conventional droop {row['baseline.system_efficiency']:.4f}); "
            f"worst PCC |V| {row['worst_pcc_v_pu']:.4f} (droop {row['baseline.worst_pcc_v_pu']:.4f})",
        ]
    if result.stability is not None:
        parts += ["", stability_line(result.stability)]
    if result.check:
        check = result.check
        err = check.get("max_error", {})
        parts += [
            f"Newton re-check: {'passed' if check['passed'] else 'FAILED'}"
            + (
                f" (max |dV| {err['v_pu']:.1e} p.u., capacity excess {check['capacity_excess_kva']:.1e} kVA)"
                if err
                else ""
            )
        ]
        parts += [f"  {p}" for p in check["problems"]]
    return "\n".join(parts)


def stability_line(st: Mapping[str, Any]) -> str:
    """The EOPF optimum's small-signal verdict: the rightmost mode where the case's own
    settings put it and where the optimum does, against the required margin if any."""
    if "min_damping_per_s" not in st and not st.get("checked"):
        return f"small-signal stability {st.get('message', 'not checked')}"
    own = st.get("case_max_real_part")
    moved = f" (the case's own settings: {own:.4g} 1/s)" if own is not None else ""
    line = f"small-signal: rightmost mode at {st['max_real_part']:.4g} 1/s{moved}"
    if "min_damping_per_s" in st:
        verdict = "met" if st["met"] else "NOT met"
        return f"{line}, required <= -{st['min_damping_per_s']:g} ({verdict}, {st['cuts']} stability cuts)"
    status = st.get("status", "stable" if st["stable"] else "unstable")
    return f"{line}: {'UNSTABLE' if status == 'unstable' else status}"


def profile_summary(run: ProfileRun, source: str, profile: str) -> str:
    s = run.summary
    eopf, base = s["eopf"], s["baseline"]

    def fmt(value: Any, spec: str) -> str:
        return "-" if value is None else format(value, spec)

    parts = [
        f"mgflow opf: {source} along {profile}: {s['optimal']} of {s['steps']} steps optimal, {s['time_s']:.3f} s",
        "",
        table(
            [
                "step",
                "status",
                "objective",
                "eta sys",
                "eta sys droop",
                "worst |V| p.u.",
                "droop p.u.",
                "IPOPT it",
                "ms",
            ],
            (
                (
                    r["step"],
                    r["status"],
                    r["objective"],
                    r.get("system_efficiency"),
                    r.get("baseline.system_efficiency"),
                    r.get("worst_pcc_v_pu"),
                    r.get("baseline.worst_pcc_v_pu"),
                    r.get("iterations"),
                    (r.get("solve_time_s") or 0.0) * 1e3,
                )
                for r in run.rows
            ),
            ["s", "s", ".5g", ".4f", ".4f", ".4f", ".4f", "d", ".1f"],
        ),
        "",
        f"over the {s['compared_steps']} steps both solved: system efficiency "
        f"EOPF {fmt(eopf['system_efficiency'], '.4f')}, conventional droop {fmt(base['system_efficiency'], '.4f')} "
        f"(gain {fmt(s['efficiency_gain_pct'], '.2f')} points)",
        f"worst unit efficiency EOPF {fmt(eopf['worst_unit_efficiency'], '.4f')}, "
        f"droop {fmt(base['worst_unit_efficiency'], '.4f')}; "
        f"worst PCC |V| EOPF {fmt(eopf['worst_pcc_v_pu'], '.4f')}, droop {fmt(base['worst_pcc_v_pu'], '.4f')} p.u.",
    ]
    if s["failed"]:
        parts += ["", "failed steps:", *(f"  {f['step']}: {f['status']}: {f['message']}" for f in s["failed"])]
    return "\n".join(parts)


def validation_summary(validation: Validation, source: str) -> str:
    """Power flow against the simulated steady state, per bus and per unit (thesis Table 2.6)."""
    v = validation
    parts = [
        f"mgflow validate: {v.case_name or source} ({source})",
        f"simulation from the flat start: {v.simulated_s:g} s simulated in {v.steps} steps, {v.wall_s:.2f} s; "
        f"max |dx/dt| at the end {v.max_derivative:.1e} p.u./s",
        f"frequency: power flow {v.frequency_hz[0]:.9f} Hz, simulation {v.frequency_hz[1]:.9f} Hz",
        "",
        table(
            ["bus", "|V| PF", "angle PF", "|V| sim", "angle sim", "error |V|", "error angle"],
            [
                (
                    b["id"],
                    b["v_pu_pf"],
                    b["angle_deg_pf"],
                    b["v_pu_sim"],
                    b["angle_deg_sim"],
                    b["v_error_pu"],
                    b["angle_error_deg"],
                )
                for b in v.buses
            ],
            ["s", ".7f", ".6f", ".7f", ".6f", ".2e", ".2e"],
        ),
        "",
        table(
            ["unit", "P PF kW", "Q PF kvar", "P sim kW", "Q sim kvar", "error P pu", "error Q pu"],
            [
                (
                    u["id"],
                    u["p_kw_pf"],
                    u["q_kvar_pf"],
                    u["p_kw_sim"],
                    u["q_kvar_sim"],
                    u["p_error_pu"],
                    u["q_error_pu"],
                )
                for u in v.units
            ],
            ["s", ".6f", ".6f", ".6f", ".6f", ".2e", ".2e"],
        ),
        "",
        "max error: " + ", ".join(f"{key} {value:.2e}" for key, value in v.max_error.items()),
        "passed" if v.passed else "FAILED: " + "; ".join(v.failures()),
    ]
    return "\n".join(parts)


def modes_summary(modes: Modes, case_name: str, source: str, count: int) -> str:
    dominant = modes.dominant(count)
    rows: list[tuple[Any, ...]] = []
    for k in dominant:
        lam = modes.eigenvalues[k]
        states = ", ".join(f"{name} {share:.2f}" for name, share in modes.top_states(k))
        rows.append((len(rows) + 1, lam.real, abs(lam.imag), modes.frequency_hz[k], modes.damping_ratio[k], states))
    verdict = {
        "stable": f"stable: every eigenvalue has a real part <= {modes.max_real_part:.4g} 1/s",
        "marginal": f"marginal: the rightmost eigenvalue has a real part of {modes.max_real_part:.4g} 1/s, "
        f"within the margin of +-{MARGINAL_RATE_PER_S:g} 1/s",
        "unstable": f"UNSTABLE: the rightmost eigenvalue has a real part of {modes.max_real_part:.4g} 1/s",
    }[modes.status]
    worst = min(range(len(modes.eigenvalues)), key=lambda k: modes.damping_ratio[k])
    return "\n".join(
        [
            f"mgflow modes: {case_name or source} ({source})",
            f"{len(modes.eigenvalues)} modes ({modes.n_structural} structural modes of the invariants removed)",
            verdict,
            f"least damped: {modes.eigenvalues[worst].real:.4g} +- {abs(modes.eigenvalues[worst].imag):.4g}j, "
            f"damping ratio {modes.damping_ratio[worst]:.4f}",
            "",
            f"the {len(rows)} rightmost modes (one of each conjugate pair):",
            table(
                ["#", "real 1/s", "imag rad/s", "f Hz", "damping", "largest participation"],
                rows,
                ["d", ".4f", ".4f", ".3f", ".4f", "s"],
            ),
        ]
    )


def check_summary(report: dict[str, Any], result_path: str, case_path: str) -> str:
    """The verdict, each quantity's largest difference beside its tolerance in one unit,
    then the problems (named by the case's key of the constraint)."""
    errors = report.get("max_error") or {}
    lines = [
        f"mgflow check: {result_path} against {case_path}: {'PASSED' if report['passed'] else 'FAILED'}",
    ]
    if errors:
        tolerance = report["tolerance"]
        lines += [
            "",
            table(
                ["quantity", "largest difference to the Newton power flow", "tolerance"],
                [(label, errors[key], tolerance[key]) for label, key in _CHECKED],
                ["s", ".3e", ".1e"],
            ),
            f"capacity excess {report['capacity_excess_kva']:.3e} kVA; "
            f"objective recomputed {report['objective_recomputed']:.9g}",
        ]
    if "max_real_part" in report:
        lines.append(f"rightmost mode {report['max_real_part']:.4g} 1/s")
    lines += [f"problem: {p}" for p in report["problems"]]
    return "\n".join(lines)


_CHECKED = (
    ("|V| p.u.", "v_pu"),
    ("angle deg", "angle_deg"),
    ("frequency Hz", "frequency_hz"),
    ("unit P kW", "p_kw"),
    ("unit Q kvar", "q_kvar"),
)


def sweep_summary(study: SweepStudy, source: str) -> str:
    """A row per loading factor: frequency, the lowest |V| and where, the most loaded unit."""
    case = study.case
    lines = [f"mgflow sweep: {case.name or source} ({source})", ""]
    for label, points in study.points.items():
        if len(study.points) > 1:
            lines.append(f"{label}:")
        rows: list[tuple[Any, ...]] = []
        for point in points:
            result = point.result
            if result is None:
                rows.append((point.lam, "no", None, None, "", None, ""))
                continue
            buses = result.buses.columns
            k = min(range(len(buses["id"])), key=lambda i: buses["v_pu"][i])
            units = [d for d in result.dgs if d["loading_pct"] is not None and d["loading_pct"] == d["loading_pct"]]
            top = max(units, key=lambda d: d["loading_pct"]) if units else None
            rows.append(
                (
                    point.lam,
                    "yes",
                    result.frequency_hz,
                    buses["v_pu"][k],
                    str(buses["id"][k]),
                    top["loading_pct"] if top else None,
                    top["id"] if top else "",
                )
            )
        lines += [
            table(
                ["lambda", "converged", "frequency Hz", "lowest |V| p.u.", "at", "highest loading %", "unit"],
                rows,
                ["g", "s", ".6f", ".6f", "s", ".1f", "s"],
            ),
            "",
        ]
    converged = sum(p.converged for p in study.main)
    if study.limit is not None:
        lines.append(f"loadability limit (nose point): lambda_max = {study.limit.lambda_max:.6f}")
    if study.limit_error is not None:
        lines.append(f"loadability limit not found: {study.limit_error}")
    for v in study.violations:
        where = f"{v.element}: " if v.element else ""
        lines.append(f"  lambda {v.lam:g}: {where}{v.kind}: {v.detail}")
    first = f"; first limit crossed at lambda {study.violations[0].lam:g}" if study.violations else "; no limit crossed"
    lines.append(f"{converged} of {len(study.lambdas)} points converged{first}")
    return "\n".join(lines)


def pss_summary(result: Any, source: str) -> str:
    """Iterations and mismatches (thesis Table 4.3; per cycle for brute force, the first and
    last ones), the Floquet verdict, THD per node; the time line follows once the outputs
    are written (``pss_time_line``)."""
    history = [(str(k), m) for k, m in enumerate(result.mismatch_history)]
    rows = (
        history
        if len(history) <= 2 * SHOWN_CYCLES
        else [*history[:SHOWN_CYCLES], ("...", None), *history[-SHOWN_CYCLES:]]
    )
    mu = result.multipliers
    if result.stable is None:
        verdict = f"stability not assessed: {result.method} forms no transition matrix, so no Floquet multipliers"
    else:
        top, rate = result.max_abs_multiplier, result.floquet_rate_per_s
        verdict = {
            "stable": f"stable: max |mu| = {top:.6f} < 1",
            "marginal": f"marginal: max |mu| = {top:.9f}, ln|mu| / T = {rate:.3g} 1/s within the margin of "
            f"+-{MARGINAL_RATE_PER_S:g} 1/s",
            "unstable": f"UNSTABLE: max |mu| = {top:.6f} >= 1 (ln|mu| / T = {rate:.3g} 1/s)",
        }[result.status]
        verdict += (
            f" (eigenvector residuals up to {result.floquet_residual:.1e})"
            if result.floquet_residual
            else f" (Phi formed whole, {len(mu)} multipliers; the {min(len(mu), SHOWN_MULTIPLIERS)} largest below)"
        )
        if result.phi_mismatch_pu:
            verdict += f"\nPhi of the last Newton iterate, {result.phi_mismatch_pu:.1e} p.u. from periodic"
    harmonics = [(r["id"], r["h1_pu"], r["thd_pct"]) for r in result.harmonics]
    step = "cycle" if result.method == "bf" else "iteration"
    carrier = f"m_f = {result.m_f}" if result.switched else "no unit switches (averaged bridges only): no carrier"
    return "\n".join(
        [
            f"mgflow pss: {result.case_name or source} ({source}), method {result.method}",
            f"{result.n_states} states, T = {result.period_s * 1e3:.7g} ms (f = {1.0 / result.period_s:.8g} Hz), "
            f"{carrier}, "
            f"{result.steps_per_period} steps per period, start: {result.init}, {result.cycles:g} periods integrated",
            table([step, MISMATCH_OF.get(result.method, "max |P(x0) - x0| p.u.")], rows, ["s", ".3e"]),
            "",
            verdict,
            *(
                [
                    table(
                        ["#", "|mu|", "re", "im"],
                        [(k + 1, abs(m), m.real, m.imag) for k, m in enumerate(mu[:SHOWN_MULTIPLIERS])],
                        ["d", ".6f", ".6f", ".6f"],
                    )
                ]
                if len(mu)
                else []
            ),
            "",
            table(["node", "h1 p.u.", "THD %"], harmonics, ["s", ".5f", ".3f"]),
        ]
    )


def pss_time_line(result: Any, written_s: float | None = None, total_s: float | None = None) -> str:
    """Each phase's time; the command adds its writing of --out and --plot (which can take
    longer than the solve) and the wall time from its start, imports and case included."""
    parts = [f"{k} {v:.3f} s" for k, v in result.timings_s.items()]
    if written_s is not None:
        parts.append(f"writing {written_s:.3f} s")
    line = f"time: {', '.join(parts)}"
    return line if total_s is None else f"{line}; total {total_s:.3f} s from the command's start"


SHOWN_CYCLES = 10
MISMATCH_OF = {  # what a method's mismatch measures, where it is not the period map's
    "fd": "max |C(x_c) - x_c+1| p.u. (every carrier)",
    "end": "max |P_T/2(x0) - S x0| p.u.",
}
SHOWN_MULTIPLIERS = 10


def methods_summary(comparison: Any, source: str) -> str:
    """Thesis Tables 2.1-2.2 and 4.2-4.4 for the case: each method's mismatch per iteration
    (brute force: its first and last cycles), then cycles, time, time relative to brute
    force and max |mu|."""
    runs = comparison.runs
    depth = max((len(r.mismatch_history) for r in runs if r.method != "bf"), default=0)
    headers = ["iteration", *[r.method for r in runs if r.method != "bf"]]
    history_rows = [
        (k, *[r.mismatch_history[k] if k < len(r.mismatch_history) else None for r in runs if r.method != "bf"])
        for k in range(depth)
    ]
    table_rows = comparison.tables()["methods"]
    summary = [
        (
            row["id"],
            "yes" if row["converged"] else "no",
            row["iterations"],
            row["cycles"],
            row["time_s"],
            row["relative_to_bf"],
            row["max_abs_mu"],
            row["orbit_gap_pu"],
        )
        for row in table_rows
    ]
    notes = [f"{run.method}: {run.message}" for run in runs if run.message]
    bf = next((r for r in runs if r.method == "bf"), None)
    if bf is not None and bf.mismatch_history:
        notes.insert(0, f"bf: {len(bf.mismatch_history) - 1} cycles, last mismatch {bf.mismatch_history[-1]:.3e} p.u.")
    fastest = comparison.fastest()
    return "\n".join(
        [
            f"mgflow pss --compare-methods: {comparison.case_name or source} ({source}), start {comparison.init}, "
            f"tol {comparison.tol:g} p.u.",
            table(headers, history_rows, ["d"] + [".3e"] * (len(headers) - 1)),
            "",
            table(
                ["method", "converged", "iterations", "cycles", "time s", "T_bf / T", "max |mu|", "|x0 - x0_nk|"],
                summary,
                ["s", "s", "d", "g", ".3f", ".2f", ".6f", ".1e"],
            ),
            "",
            *notes,
            f"fastest to {comparison.tol:g} with the leading Floquet multipliers: {fastest or 'none'}; "
            f"with every one (Phi formed): {comparison.fastest(every_multiplier=True) or 'none'}",
            "time: solve and multipliers, without the build and compile paid once (T_bf: brute force's, "
            "projected from its contraction where capped)",
        ]
    )


_UNITS_SAID = {
    "passive": "passive (LC filters, bridges shorted)",
    "closed-loop": "closed-loop (the averaged model linearised, every loop active; positive sequence)",
}


_LOADS_SAID = {
    "impedance": "the series R-L (R-C) that draws their power",
    "admittance": "conj(S)/|V|^2 on the space vector (the time-domain model's law)",
}


LOOP_ORDERS = 2.0  # below this order a closed-loop Z shows the averaged model's slow modes


def scan_summary(result: Any, source: str) -> str:
    """Per bus its resonances (the thesis's Fig. 1.14 in numbers), then one warning per
    switching band that a resonance lies near."""
    loops = result.units == "closed-loop"
    rows = [
        (
            r.bus,
            f"{r.kind}, loops" if loops and r.f_hz / result.f_nominal_hz < LOOP_ORDERS else r.kind,
            r.f_hz,
            r.f_hz / result.f_nominal_hz,
            r.z_ohm,
            r.quality,
        )
        for r in result.resonances
    ]
    marked = any(row[1].endswith(", loops") for row in rows)
    return "\n".join(
        [
            f"mgflow scan: {result.case_name or source} ({source}), {len(result.f_hz)} points "
            f"{result.f_hz[0]:g}-{result.f_hz[-1]:g} Hz, units {_UNITS_SAID[result.units]}, "
            f"power loads as {_LOADS_SAID[result.power_loads]}",
            table(
                ["bus", "kind", "f Hz", "order", f"|Z| {result.z_unit}", "Q"],
                rows,
                ["s", "s", ".2f", ".3f", ".4g", ".1f"],
            ),
            *(
                [
                    f"Z = 0 at {', '.join(result.shorted)}: held by an ideal source (a slack, a pv source or a "
                    "unit without a filter)"
                ]
                if result.shorted
                else []
            ),
            *(
                [
                    f"loops: rows below order {LOOP_ORDERS:g} are the controls', not the network's: there the "
                    "closed-loop Z is shaped by the averaged model's modes slower than f1 (the units' droop, power "
                    "filters, voltage and current loops, the loads' currents), which a current at f1 - f_m or "
                    "f1 + f_m excites (mgflow modes lists them); --units passive has the network's alone."
                ]
                if marked
                else []
            ),
            *(f"note: {note}" for note in result.notes),
            "",
            *(band_warnings(result) or ["no resonance near a switching band"]),
            *_harmonic_lines(result),
        ]
    )


def band_warnings(result: Any) -> list[str]:
    """One line per switching band near which resonances lie: the units whose band it is and
    each resonance (bus and frequency) once, however many units share the band."""
    by_band: dict[int, tuple[dict[str, None], dict[tuple[str, float, float], None]]] = {}
    for w in result.warnings:
        units, found = by_band.setdefault(w.band_order, ({}, {}))
        units[w.unit] = None
        found[(w.bus, w.f_hz, w.order)] = None
    lines = []
    for band, (units, found) in sorted(by_band.items()):
        where = ", ".join(f"{bus} {f_hz:.1f} Hz (order {order:.2f})" for bus, f_hz, order in found)
        lines.append(
            f"WARNING: resonance at {where} within {100 * result.band_tolerance:g} % of the switching band "
            f"{band} of {', '.join(units)}"
        )
    return lines


def _harmonic_lines(result: Any) -> list[str]:
    h = result.harmonics
    if h is None:
        return []
    rows = []
    for k, bus in enumerate(h.buses):
        top = sorted(range(len(h.orders)), key=lambda j: -h.amplitude_pu[j, k])[:3]
        largest = ", ".join(
            f"{int(h.orders[j])}: {100 * h.amplitude_pu[j, k] / h.fundamental_pu[k]:.3f} %" for j in top
        )
        rows.append((bus, float(h.thd_pct[k]), largest))
    return [
        "",
        "predicted switching harmonics (SPWM sidebands behind the filters, the controls not responding):",
        table(["bus", "THD %", "largest (order: % of the fundamental)"], rows, ["s", ".3f", "s"]),
    ]


def simulation_summary(sim: Simulation, summary: Mapping[str, Any], source: str, t_end_s: float, init: str) -> str:
    """What ``mgflow simulate`` prints; ``summary`` is ``sim.to_dict()``, ``t_end_s`` and
    ``init`` as the command was given them."""
    model = sim.model
    frequency = summary["frequency_hz"]
    lines = [
        f"mgflow simulate: {model.net.case.name or source} ({source}), {t_end_s:g} s from the {init} start",
        f"{sim.steps} steps, {sim.wall_s:.3f} s wall, {model.n_x} states, {model.n_z} algebraic variables",
        *(f"event {e}" for e in summary["events"]),
        f"frequency: min {frequency['min']:.6f} Hz, max {frequency['max']:.6f} Hz, final {frequency['final']:.6f} Hz",
        f"max |dx/dt| at the end: {summary['max_derivative_pu_s']:.2e} p.u./s",
    ]
    for dg, final in summary["units"].items():
        state = f"final P {final['p_kw']:.4f} kW, Q {final['q_kvar']:.4f} kvar"
        lines.append(f"{dg}: {state if final['connected'] else 'disconnected'}")
    return "\n".join(lines)


def batch_summary(summary: BatchSummary) -> str:
    """What ``mgflow batch`` prints: one line, the rows being in its --out."""
    failed = sum(summary.failed.values())
    kinds = ", ".join(f"{n} {s}" for s, n in summary.failed.items()) or "none"
    return (
        f"mgflow batch: {summary.done} scenarios solved now, {summary.skipped} already done, {failed} failed in "
        f"all ({kinds}); results in {summary.output}"
    )
