"""The ``mgflow`` command. The only place that turns errors into exit codes and messages.

Exit codes: 0 success, 1 no convergence (or a failed check), 2 bad input, 3 OPF infeasible,
4 sweep limits crossed, 5 unstable operating point (modes).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from functools import wraps
from pathlib import Path
from typing import Any, TypeVar

import click

from mgflow.errors import CaseError, ConvergenceError

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2

F = TypeVar("F", bound=Callable[..., Any])


def _report_errors(command: F) -> F:
    @wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except CaseError as error:
            click.echo(f"error: {error}", err=True)
            for other in error.also:
                click.echo(f"error: {other}", err=True)
            sys.exit(EXIT_BAD_INPUT)

    return wrapper  # type: ignore[return-value]


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mgflow")
def main() -> None:
    """Steady state of AC microgrids with droop and hierarchically controlled units."""


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the summary.")
@click.option(
    "--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), help="Write result.json and CSV tables here."
)
@click.option(
    "--tol",
    type=click.FloatRange(min=0, min_open=True),
    default=1e-8,
    show_default=True,
    help="Tolerance on max |mismatch|, p.u.",
)
@click.option("--max-iter", type=click.IntRange(min=1), default=30, show_default=True, help="Newton iteration limit.")
@click.option("-v", "--verbose", is_flag=True, help="Print the mismatch of each iteration as it is computed (stderr).")
@click.option("--enforce-q-lims", is_flag=True, help="Hold pv sources at q_min/q_max_kvar when they would leave them.")
@click.option(
    "--init",
    type=click.Choice(["file", "flat", "dc"]),
    default="file",
    show_default=True,
    help="Start of the iteration: the buses' v_start_pu/angle_start_deg (a MATPOWER file's VM, VA; flat where "
    "absent), a flat start, or the DC power flow's angles.",
)
@_report_errors
def solve(
    case_path: Path,
    as_json: bool,
    out_dir: Path | None,
    tol: float,
    max_iter: int,
    verbose: bool,
    enforce_q_lims: bool,
    init: str,
) -> None:
    """Newton-Raphson power flow of CASE (a YAML case or a MATPOWER .m file)."""
    from mgflow.case.reader import load_case
    from mgflow.pf.solve import solve as plain_solve
    from mgflow.pf.solve import solve_with_q_limits
    from mgflow.report.files import to_json, write_tables
    from mgflow.report.text import summary

    start = time.perf_counter()
    case = load_case(case_path)
    loaded = time.perf_counter()
    for note in case.notes:
        click.echo(f"note: {note}", err=True)

    def progress(iteration: int, mismatch: float) -> None:
        click.echo(f"iteration {iteration:3d}  max mismatch {mismatch:.3e} p.u.", err=True)

    try:
        solve_case = solve_with_q_limits if enforce_q_lims else plain_solve
        result = solve_case(case, tol=tol, max_iter=max_iter, on_iteration=progress if verbose else None, init=init)
    except ConvergenceError as error:
        if as_json:
            click.echo(
                to_json(
                    {
                        "converged": False,
                        "iterations": error.iterations,
                        "mismatch_history": error.mismatch_history,
                        "worst_equation": error.worst_equation,
                        "worst_mismatch": error.worst_mismatch,
                        "message": str(error),
                    }
                )
            )
        click.echo(f"not converged: {error}", err=True)
        sys.exit(EXIT_NOT_CONVERGED)
    result.timings_s["load"] = loaded - start
    data = result.to_dict()
    if out_dir is not None:
        written = write_tables(out_dir, data, ("buses", "dgs", "sources", "loads", "lines", "feeders"), "result.json")
        click.echo(f"wrote {', '.join(str(p) for p in written)}", err=True)
    if as_json:
        click.echo(to_json(data))
    else:
        click.echo(summary(result, str(case_path)))


@main.command("format")
def format_reference() -> None:
    """Print the case-format reference (derived from the schema)."""
    from mgflow.case.docs import reference

    click.echo(reference())


EXIT_INFEASIBLE = 3


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--profile",
    "profile_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="CSV of loads and capacities per step.",
)
@click.option(
    "--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), help="Write JSON and CSV results here."
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the summary.")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path), help="Write PNG figures here.")
@_report_errors
def opf(case_path: Path, profile_path: Path | None, out_dir: Path | None, as_json: bool, plot_dir: Path | None) -> None:
    """Extended optimal power flow: droop gains and set-points of every droop unit.

    Exit codes: 0 optimal (every step of a profile); 3 infeasible or solver failure; 2 bad input.
    """
    from mgflow.case.reader import load_case
    from mgflow.opf.run import run_profile
    from mgflow.report.files import to_json, write_csv, write_tables
    from mgflow.report.text import opf_summary, profile_summary
    from mgflow.studies.profile import Step, read_profile

    case = load_case(case_path)
    steps = read_profile(profile_path, case) if profile_path else [Step("case", ())]
    if profile_path is None:
        run = run_profile(case, steps)
    else:
        with click.progressbar(length=len(steps), label="EOPF steps", file=sys.stderr, show_pos=True) as bar:
            run = run_profile(case, steps, on_step=lambda index, label: bar.update(1))
    ok = run.summary["optimal"] == run.summary["steps"]
    if profile_path is None:
        result = run.results[0]
        assert result is not None
        data = result.to_dict()
        data["baseline"] = {k.removeprefix("baseline."): v for k, v in run.rows[0].items() if k.startswith("baseline.")}
        if out_dir is not None:
            write_tables(out_dir, data, ("dgs", "buses"), "result.json")
        text = to_json(data) if as_json else opf_summary(case, result, run.rows[0], str(case_path))
    else:
        data = {"summary": run.summary, "steps": run.rows}
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            write_csv(out_dir / "profile.csv", run.rows)
            (out_dir / "summary.json").write_text(to_json(run.summary) + "\n", encoding="utf-8")
        text = to_json(data) if as_json else profile_summary(run, str(case_path), str(profile_path))
    if plot_dir is not None:
        from mgflow.report.plots import plot_profile

        for path in plot_profile(case, run, plot_dir):
            click.echo(f"wrote {path}", err=True)
    click.echo(text)
    if not ok:
        for failed in run.summary["failed"]:
            click.echo(f"step {failed['step']}: {failed['status']}: {failed['message']}", err=True)
        sys.exit(EXIT_INFEASIBLE)


@main.command()
@click.argument("result_path", metavar="RESULT.json", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False, path_type=Path))
@_report_errors
def check(result_path: Path, case_path: Path) -> None:
    """Recompute an EOPF result's operating point, constraints and objective with the
    Newton power flow. Exit 0 when it holds to 1e-6 p.u., 1 when it does not."""
    import json

    from mgflow.case.reader import load_case
    from mgflow.opf.optimize import check_result
    from mgflow.report.files import to_json

    try:
        reported = json.loads(result_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CaseError(f"cannot read the result: {exc}", str(result_path)) from None
    missing = [
        k for k in ("dgs", "buses", "objective", "frequency_hz") if not isinstance(reported, dict) or k not in reported
    ]
    if missing:
        raise CaseError(f"not an EOPF result (missing {', '.join(missing)})", str(result_path))
    case = load_case(case_path)
    known = {dg["id"] for dg in case.dgs}
    for dg in reported["dgs"]:
        if dg.get("id") not in known:
            raise CaseError(f"unit {dg.get('id')!r} is not in the case", str(result_path), "dgs")
    report = check_result(reported, case)
    click.echo(to_json(report))
    sys.exit(EXIT_OK if report["passed"] else EXIT_NOT_CONVERGED)


EXIT_LIMITS = 4


def _lambdas(text: str) -> list[float]:
    try:
        start, stop, step = (float(v) for v in text.split(":"))
    except ValueError:
        raise click.BadParameter("expected START:STOP:STEP, e.g. 0:1:0.05") from None
    if step <= 0 or stop < start:
        raise click.BadParameter("STEP must be > 0 and STOP >= START")
    count = round((stop - start) / step) + 1
    return [start + k * step for k in range(count) if start + k * step <= stop + 1e-12 * max(1.0, abs(stop))]


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--load", "loads", help="Loads to scale, comma-separated ids.")
@click.option("--all-loads", is_flag=True, help="Scale every load.")
@click.option("--lambda", "lam", required=True, help="START:STOP:STEP of the loading factor: P = P0 (1 + lambda).")
@click.option("--compare", type=click.Choice(["droop"]), help="Also sweep with hierarchical units on plain droop.")
@click.option("--to-limit", is_flag=True, help="Continue past the last point to the loadability limit (nose).")
@click.option("--pv-buses", help="Buses of the P-V plot, comma-separated (default: every network bus).")
@click.option("--fail-on", type=click.Choice(["limits"]), help="Exit 4 if a point leaves a limit or does not converge.")
@click.option(
    "--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), help="Write sweep.csv and friends here."
)
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path), help="Write PNG figures here.")
@click.option(
    "--tol", type=click.FloatRange(min=0, min_open=True), default=1e-8, show_default=True, help="Newton tolerance, p.u."
)
@_report_errors
def sweep(
    case_path: Path,
    loads: str | None,
    all_loads: bool,
    lam: str,
    compare: str | None,
    to_limit: bool,
    pv_buses: str | None,
    fail_on: str | None,
    out_dir: Path | None,
    plot_dir: Path | None,
    tol: float,
) -> None:
    """Load sweep, optionally against droop control and up to the loadability limit.

    P = P0 (1 + lambda) at the load's power factor (thesis eq. 2.48-2.49).

    Exit codes: 0 done; 4 with --fail-on limits when a limit is crossed; 2 bad input.
    """
    from mgflow.case.reader import load_case
    from mgflow.report.files import to_json, write_csv
    from mgflow.studies.sweep import difference_row, droop_only, first_violations, point_row
    from mgflow.studies.sweep import sweep as run_sweep

    if bool(loads) == all_loads:
        raise click.UsageError("give either --load ID[,ID...] or --all-loads")
    case = load_case(case_path)
    bus_ids = [b["id"] for b in case.buses]
    pv_plot = pv_buses.split(",") if pv_buses else bus_ids
    for bus in pv_plot:
        if bus not in bus_ids:
            raise CaseError(f"--pv-buses: unknown bus {bus!r}", case.source, "buses", bus)
    load_ids = None if all_loads else [s.strip() for s in (loads or "").split(",") if s.strip()]
    lambdas = _lambdas(lam)
    cases = {"hierarchical" if compare else "case": case}
    if compare:
        cases["droop"] = droop_only(case)
    points = {}
    for label, which in cases.items():
        with click.progressbar(length=len(lambdas), label=f"sweep ({label})", file=sys.stderr, show_pos=True) as bar:
            points[label] = run_sweep(which, lambdas, load_ids, tol=tol, on_point=lambda index, point: bar.update(1))
    main_points = next(iter(points.values()))
    violations = first_violations(case, main_points)
    summary: dict[str, Any] = {
        "points": len(lambdas),
        "converged": sum(p.converged for p in main_points),
        "violations": [vars(v) for v in violations],
    }
    limit = None
    if to_limit:
        from mgflow.studies.continuation import loadability_after

        try:
            limit = loadability_after(case, load_ids, main_points)
        except ConvergenceError as error:
            click.echo(f"loadability limit not found: {error}", err=True)
            sys.exit(EXIT_NOT_CONVERGED)
        summary["lambda_max"] = limit.lambda_max
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_csv(out_dir / "sweep.csv", [point_row(p) for p in main_points])
        if compare:
            write_csv(out_dir / "sweep_droop.csv", [point_row(p) for p in points["droop"]])
            rows = [difference_row(a, b) for a, b in zip(points["hierarchical"], points["droop"], strict=True)]
            write_csv(out_dir / "compare.csv", rows)
        if limit is not None:
            write_csv(out_dir / "pv.csv", limit.rows(bus_ids))
        (out_dir / "summary.json").write_text(to_json(summary) + "\n", encoding="utf-8")
    if plot_dir is not None:
        from mgflow.report.plots import plot_comparison, plot_pv

        written = []
        if compare:
            written += plot_comparison(points["hierarchical"], points["droop"], plot_dir)
        if limit is not None:
            written.append(plot_pv(limit, pv_plot, bus_ids, plot_dir))
        for path in written:
            click.echo(f"wrote {path}", err=True)
    converged = summary["converged"]
    click.echo(f"mgflow sweep: {case.name or case_path}: {converged} of {len(lambdas)} points converged")
    if limit is not None:
        click.echo(f"loadability limit (nose point): lambda_max = {limit.lambda_max:.6f}")
    for v in violations:
        where = f"{v.element}: " if v.element else ""
        click.echo(f"  lambda {v.lam:g}: {where}{v.kind}: {v.detail}")
    if fail_on == "limits" and violations:
        click.echo(f"limits crossed: {len(violations)} (first at lambda {violations[0].lam:g})", err=True)
        sys.exit(EXIT_LIMITS)


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--scenarios",
    "scenarios_path",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="CSV, a scenario a row.",
)
@click.option(
    "--out",
    "out_path",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Results CSV (appended as they finish).",
)
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True, help="Local worker processes.")
@click.option("--scheduler", help="Address of a Dask distributed scheduler (tcp://host:port).")
@click.option("--opf", "use_opf", is_flag=True, help="EOPF per scenario instead of a power flow.")
@click.option("--resume", is_flag=True, help="Skip the scenarios already in --out.")
@_report_errors
def batch(
    case_path: Path,
    scenarios_path: Path,
    out_path: Path,
    workers: int,
    scheduler: str | None,
    use_opf: bool,
    resume: bool,
) -> None:
    """Power flow (or EOPF) of every scenario of a CSV, locally or on a Dask cluster.

    Exit codes: 0 every scenario solved; 1 some failed (recorded in --out); 2 bad input.
    """
    from mgflow.case.reader import load_case
    from mgflow.studies.batch import done_scenarios, run_batch
    from mgflow.studies.profile import read_profile

    case = load_case(case_path)
    steps = read_profile(scenarios_path, case, check_steps=False)
    already = len(done_scenarios(out_path)) if resume else 0
    with click.progressbar(length=len(steps), label="batch", file=sys.stderr, show_pos=True) as bar:
        bar.update(already)
        summary = run_batch(
            case, steps, out_path, opf=use_opf, workers=workers, scheduler=scheduler, resume=resume, on_rows=bar.update
        )
    failed = sum(summary.failed.values())
    click.echo(
        f"mgflow batch: {summary.done} scenarios solved now, {summary.skipped} already done, {failed} failed in all "
        f"({', '.join(f'{n} {s}' for s, n in summary.failed.items()) or 'none'}); results in {summary.output}"
    )
    if failed:
        sys.exit(EXIT_NOT_CONVERGED)


EXIT_UNSTABLE = 5
MODES_CHECK_MAX_STATES = 2000  # simulate checks the stability of its start below this size


def _simulation_columns(columns: dict[str, Any]) -> tuple[list[str], Any]:
    import numpy as np

    names = list(columns)
    return names, np.column_stack([columns[name] for name in names])


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--t-end", "t_end", type=click.FloatRange(min=0, min_open=True), required=True, help="End time, s.")
@click.option(
    "--events", "events_path", type=click.Path(exists=True, dir_okay=False, path_type=Path), help="Events (YAML)."
)
@click.option(
    "--init",
    type=click.Choice(["pf", "flat"]),
    default="pf",
    show_default=True,
    help="Start at the power-flow solution (an equilibrium) or at the energised flat point.",
)
@click.option(
    "--dt-out", type=click.FloatRange(min=0, min_open=True), default=1e-3, show_default=True, help="Output step, s."
)
@click.option("--rtol", type=click.FloatRange(min=0, min_open=True), default=1e-8, show_default=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), help="Write timeseries.csv here.")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path), help="Write PNG figures here.")
@_report_errors
def simulate(
    case_path: Path,
    t_end: float,
    events_path: Path | None,
    init: str,
    dt_out: float,
    rtol: float,
    out_dir: Path | None,
    plot_dir: Path | None,
) -> None:
    """Time-domain simulation of the averaged model of CASE (IDAS, BDF with exact Jacobian).

    Exit codes: 0 done, 1 the integration failed, 2 bad input."""
    import numpy as np

    from mgflow.case.reader import load_case
    from mgflow.dynamics.events import read_events
    from mgflow.dynamics.model import build_model
    from mgflow.dynamics.modes import operating_point_modes
    from mgflow.dynamics.simulate import simulate as run_simulation

    case = load_case(case_path)
    events = read_events(events_path) if events_path is not None else []
    model = build_model(case)
    net = model.net
    for event in events:
        if event.t_s >= t_end:
            click.echo(f"note: not applied, after --t-end: {event.describe()}", err=True)
        if event.kind == "disconnect" and not net.frequency_fixed and event.target == net.units.ids[0]:
            click.echo(
                f"note: {event.target} carries the frame of this droop island; after it trips the angles turn "
                "at the difference of the frequencies",
                err=True,
            )

    def progress(t: float, steps: int) -> None:
        click.echo(f"t = {t:8.3f} s of {t_end:g}  ({steps} steps)", err=True)

    try:
        if init == "pf" and model.n_x <= MODES_CHECK_MAX_STATES:
            # An integrator keeps an exact equilibrium even when it is unstable, until disturbed.
            modes = operating_point_modes(model)
            if not modes.stable():
                click.echo(
                    f"note: the operating point is unstable (rightmost mode {modes.max_real_part:.4g} 1/s): the "
                    "simulation stays there only until an event disturbs it",
                    err=True,
                )
        sim = run_simulation(model, t_end, events=events, init=init, dt_out_s=dt_out, rtol=rtol, on_progress=progress)
    except ConvergenceError as error:
        click.echo(f"failed: {error}", err=True)
        sys.exit(EXIT_NOT_CONVERGED)
    columns = sim.table()
    f, _ = model.derivatives(sim.x, sim.z, sim.p)
    lines = [
        f"mgflow simulate: {case.name or case_path} ({case_path}), {t_end:g} s from the {init} start",
        f"{sim.steps} steps, {sim.wall_s:.3f} s wall, {model.n_x} states, {model.n_z} algebraic variables",
        *(f"event {e.describe()}" for e in sim.events),
        f"frequency: min {np.min(columns['frequency_hz']):.6f} Hz, max {np.max(columns['frequency_hz']):.6f} Hz, "
        f"final {columns['frequency_hz'][-1]:.6f} Hz",
        f"max |dx/dt| at the end: {np.max(np.abs(f)):.2e} p.u./s",
    ]
    for dg in model.net.units.ids:
        lines.append(f"{dg}: final P {columns[f'{dg}.p_kw'][-1]:.4f} kW, Q {columns[f'{dg}.q_kvar'][-1]:.4f} kvar")
    click.echo("\n".join(lines))
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        names, data = _simulation_columns(columns)
        path = out_dir / "timeseries.csv"
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
        click.echo(f"wrote {path}", err=True)
    if plot_dir is not None:
        from mgflow.report.plots import plot_simulation

        buses = list((case.opf or {}).get("pcc") or net.node_ids[: net.n_bus])
        written = plot_simulation(columns, buses, list(net.units.ids), plot_dir)
        click.echo(f"wrote {', '.join(str(p) for p in written)}", err=True)


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the table.")
@click.option(
    "--t-max", type=click.FloatRange(min=0, min_open=True), default=120.0, show_default=True, help="Give up after, s."
)
@_report_errors
def validate(case_path: Path, as_json: bool, t_max: float) -> None:
    """The power flow of CASE against the steady state of its simulated averaged model.

    Exit codes: 0 within the tolerances, 1 not within them or no steady state, 2 bad input."""
    from mgflow.case.reader import load_case
    from mgflow.dynamics.validate import validate as run_validation
    from mgflow.report.files import to_json
    from mgflow.report.text import validation_summary

    case = load_case(case_path)
    try:
        result = run_validation(case, t_max_s=t_max)
    except ConvergenceError as error:
        click.echo(f"failed: {error}", err=True)
        sys.exit(EXIT_NOT_CONVERGED)
    click.echo(to_json(result.to_dict()) if as_json else validation_summary(result, str(case_path)))
    sys.exit(EXIT_OK if result.passed else EXIT_NOT_CONVERGED)


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--count", type=click.IntRange(min=1), default=10, show_default=True, help="Modes to list.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the table.")
@click.option(
    "--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path), help="Write eigenvalues.png here."
)
@_report_errors
def modes(case_path: Path, count: int, as_json: bool, plot_dir: Path | None) -> None:
    """Small-signal modes of CASE at its power-flow operating point.

    Exit codes: 0 stable, 5 unstable, 1 no power-flow solution, 2 bad input."""
    from mgflow.case.reader import load_case
    from mgflow.dynamics.model import build_model
    from mgflow.dynamics.modes import operating_point_modes
    from mgflow.report.files import to_json
    from mgflow.report.text import modes_summary

    case = load_case(case_path)
    try:
        result = operating_point_modes(build_model(case))
    except ConvergenceError as error:
        click.echo(f"not converged: {error}", err=True)
        sys.exit(EXIT_NOT_CONVERGED)
    if as_json:
        listed = result.dominant(count)
        click.echo(
            to_json(
                {
                    "case": case.name,
                    "stable": result.stable(),
                    "max_real_part": result.max_real_part,
                    "structural_zeros_removed": result.n_structural,
                    "modes": [
                        {
                            "real": float(result.eigenvalues[k].real),
                            "imag": float(abs(result.eigenvalues[k].imag)),
                            "frequency_hz": float(result.frequency_hz[k]),
                            "damping_ratio": float(result.damping_ratio[k]),
                            "participation": dict(result.top_states(k, 5)),
                        }
                        for k in listed
                    ],
                }
            )
        )
    else:
        click.echo(modes_summary(result, case.name, str(case_path), count))
    if plot_dir is not None:
        from mgflow.report.plots import plot_eigenvalues

        path = plot_eigenvalues(
            result.eigenvalues, f"Eigenvalues of {case.name or case_path}", plot_dir / "eigenvalues.png"
        )
        click.echo(f"wrote {path}", err=True)
    sys.exit(EXIT_OK if result.stable() else EXIT_UNSTABLE)
