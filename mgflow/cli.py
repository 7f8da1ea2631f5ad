"""The ``mgflow`` command. The only place that turns errors into exit codes and messages.

Exit codes (every command's --help lists its own): 0 success; 1 no convergence, a failed
check or a failed integration; 2 bad input; 3 OPF infeasible; 4 sweep limits crossed;
5 unstable operating point (modes); 6 an environment fault (an output path that cannot
be written, a full disk, an unreachable scheduler, a missing optional dependency); 70 an
unexpected exception: a bug of mgflow's, reported in one short block (MGFLOW_DEBUG=1 raises
it with its traceback).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import replace
from functools import wraps
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click

from mgflow import defaults
from mgflow.bounds import (
    PSS_CARRIER_STEPS,
    PSS_CYCLES,
    PSS_STATE_STEPS,
    SCAN_ENTRIES,
    SIMULATE_ROWS,
    SWEEP_POINTS,
    Cap,
)
from mgflow.errors import (
    CaseError,
    CheckFailedError,
    ConvergenceError,
    EnvironmentFaultError,
    InfeasibleError,
    LimitsCrossedError,
    MgflowError,
    SingularMatrixError,
    UnbalancedCaseError,
    UnstableError,
)

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_LIMITS, EXIT_UNSTABLE, EXIT_ENVIRONMENT = range(7)
EXIT_INTERNAL = 70  # sysexits' EX_SOFTWARE: an unexpected exception, a bug

# Every typed error's exit code and the word its message starts with, most specific first.
ERROR_TABLE: tuple[tuple[type[MgflowError], int, str], ...] = (
    (CaseError, EXIT_BAD_INPUT, "error"),
    (UnbalancedCaseError, EXIT_BAD_INPUT, "error"),  # where a balanced study is given one
    (ConvergenceError, EXIT_NOT_CONVERGED, "not converged"),
    (SingularMatrixError, EXIT_NOT_CONVERGED, "not converged"),
    (InfeasibleError, EXIT_INFEASIBLE, "infeasible"),
    (CheckFailedError, EXIT_NOT_CONVERGED, "failed"),
    (LimitsCrossedError, EXIT_LIMITS, "limits crossed"),
    (UnstableError, EXIT_UNSTABLE, "unstable"),
    (EnvironmentFaultError, EXIT_ENVIRONMENT, "error"),
    (MgflowError, EXIT_NOT_CONVERGED, "failed"),
)

if TYPE_CHECKING:
    from mgflow.case.model import Case

F = TypeVar("F", bound=Callable[..., Any])


def _with_stdout(command: F, *args: Any, **kwargs: Any) -> Any:
    """The command, its stdout flushed: a stdout that cannot take what is echoed to it (a
    full disk, a closed pipe) is an EnvironmentFaultError; an OSError of anything else stays
    what it is."""
    try:
        result = command(*args, **kwargs)
        sys.stdout.flush()
    except OSError as error:
        if not _echoed_to_stdout(error):
            raise
        # stdout is dropped, so that Python's own flush at exit does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise EnvironmentFaultError(f"cannot write to stdout: {error.strerror or error}") from None
    return result


def _echoed_to_stdout(error: OSError) -> bool:
    """Whether ``error`` was raised writing stdout: by click.echo without err, or by the flush above."""
    innermost = error.__traceback__
    while innermost is not None and innermost.tb_next is not None:
        innermost = innermost.tb_next
    if innermost is None:
        return False
    frame = innermost.tb_frame
    if frame.f_code is click.echo.__code__:
        return not frame.f_locals.get("err") and frame.f_locals.get("file") is not sys.stderr
    return frame.f_code is _with_stdout.__code__


def _report_errors(command: F) -> F:
    @wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return _with_stdout(command, *args, **kwargs)
        except MgflowError as error:
            code, word = next((code, word) for kind, code, word in ERROR_TABLE if isinstance(error, kind))
            click.echo(f"{word}: {error}", err=True)
            for other in getattr(error, "also", []):
                click.echo(f"{word}: {other}", err=True)
            sys.exit(code)
        except (click.ClickException, click.exceptions.Exit, click.Abort):
            raise  # click's own usage errors and exits: it reports them with their codes
        except Exception as error:  # a bug of mgflow's, never an input's: said as one, not hidden
            if os.environ.get("MGFLOW_DEBUG"):
                raise
            click.echo(internal_error_block(error), err=True)
            sys.exit(EXIT_INTERNAL)

    return wrapper  # type: ignore[return-value]


def internal_error_block(error: BaseException) -> str:
    """An unexpected exception in a few lines: what, where, and how to get the traceback."""
    frames = traceback.extract_tb(error.__traceback__)
    where = f" at {Path(frames[-1].filename).name}:{frames[-1].lineno} ({frames[-1].name})" if frames else ""
    return (
        f"internal error: {type(error).__name__}: {error}{where}\n"
        "this is a bug in mgflow, not in the input; MGFLOW_DEBUG=1 shows the traceback for a report"
    )


class Finite(click.ParamType):  # type: ignore[type-arg]
    """A finite number, optionally bounded: click's FloatRange lets nan and inf through."""

    name = "number"

    def __init__(self, low: float | None = None, *, open_low: bool = False, high: float | None = None) -> None:
        self.low, self.open_low, self.high = low, open_low, high

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> float:
        try:
            number = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number", param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        if self.low is not None and (number < self.low or (self.open_low and number == self.low)):
            self.fail(f"{value} must be {'>' if self.open_low else '>='} {self.low:g}", param, ctx)
        if self.high is not None and number > self.high:
            self.fail(f"{value} must be <= {self.high:g}", param, ctx)
        return number


POSITIVE = Finite(0.0, open_low=True)


def _cap_option(cap: Cap, help_text: str) -> Callable[[F], F]:
    """The option that raises ``cap`` (``mgflow.bounds``), its default the cap's."""
    return click.option(cap.option, type=click.IntRange(min=1), default=cap.default, show_default=True, help=help_text)


def _names(text: str | None, option: str) -> tuple[str, ...] | None:
    """A comma-separated option's items, stripped; None where the option is not given. An
    empty item (",", "A,,B", "A,") is refused: it names nothing."""
    if text is None:
        return None
    items = tuple(item.strip() for item in text.split(","))
    if not all(items):
        raise click.BadParameter(f"expected names separated by commas, got {text!r} (an empty name)", param_hint=option)
    return items


def _output(path: Path | None, option: str, command: str, force: bool) -> Any:
    """The checked output directory of ``option``, before any work is done."""
    from mgflow.report.output import OutputDir

    context = click.get_current_context(silent=True)
    case = context.params.get("case_path") if context is not None else None
    case_name = str(Path(case).resolve()) if case is not None else None  # the manifest tells runs' cases apart
    return None if path is None else OutputDir(path, option, command, force=force, case=case_name)


def _outputs(out_dir: Path | None, plot_dir: Path | None, command: str, force: bool) -> tuple[Any, Any]:
    """The --out and --plot directories; one and the same when both name one path."""
    out = _output(out_dir, "--out", command, force)
    if plot_dir is not None and out_dir is not None and plot_dir.resolve() == out_dir.resolve():
        return out, out
    return out, _output(plot_dir, "--plot", command, force)


def _finish(*outputs: Any) -> None:
    for out in dict.fromkeys(o for o in outputs if o is not None):
        if out is not None:
            written = out.finish()
            click.echo(f"wrote {', '.join(str(p) for p in written)}", err=True)
            if out.replaced:
                click.echo(f"replaced in {out.path} the files of earlier runs: {out.replaced}", err=True)


_FORCE = click.option("--force", is_flag=True, help="Write into a non-empty --out/--plot directory all the same.")
_F_HZ = click.option(
    "--f-hz",
    "f_hz",
    type=POSITIVE,
    help="Nominal frequency f* in Hz, replacing the case's base.f_hz: a MATPOWER file carries none and is read "
    "at 50 Hz unless this is given (case118, for one, is a 60 Hz system).",
)


def _load(case_path: Path, f_hz: float | None) -> Case:
    """The case of CASE, at the nominal frequency of --f-hz when given."""
    from mgflow.case.reader import load_case

    case = load_case(case_path)
    return case if f_hz is None else case.with_base(f_hz=f_hz)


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
    type=POSITIVE,
    default=defaults.PF_TOL_PU,
    show_default=True,
    help="Tolerance on max |mismatch|, p.u.",
)
@click.option(
    "--max-iter",
    type=click.IntRange(min=1),
    default=defaults.PF_MAX_ITER,
    show_default=True,
    help="Newton iteration limit.",
)
@click.option("-v", "--verbose", is_flag=True, help="Print the mismatch of each iteration as it is computed (stderr).")
@click.option("--enforce-q-lims", is_flag=True, help="Hold pv sources at q_min/q_max_kvar when they would leave them.")
@click.option(
    "--init",
    type=click.Choice(["file", "flat", "dc"]),
    default=defaults.PF_INIT,
    show_default=True,
    help="Start of the iteration: the buses' v_start_pu/angle_start_deg (a MATPOWER file's VM, VA; flat where "
    "absent), a flat start, or the DC power flow's angles.",
)
@click.option(
    "--vuf-limit",
    "vuf_limit_pct",
    type=POSITIVE,
    default=defaults.VUF_LIMIT_PCT,
    show_default=True,
    help="OpenDSS scripts and unbalanced cases: warn where a bus's voltage unbalance factor |V2|/|V1| exceeds this, %.",
)
@click.option(
    "--plot",
    "plot_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="OpenDSS scripts and unbalanced cases: write voltage_profile.png (the phase voltages along the feeder) here.",
)
@_FORCE
@_F_HZ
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
    vuf_limit_pct: float,
    plot_dir: Path | None,
    force: bool,
    f_hz: float | None,
) -> None:
    """Newton-Raphson power flow of CASE (a YAML case, a MATPOWER .m file, or an OpenDSS .dss
    script or unbalanced YAML case, both solved in phase coordinates).

    Exit codes: 0 converged; 1 not converged (the worst equation named); 2 bad input;
    6 --out/--plot cannot be written.

    Example: mgflow solve cases/hierarchical_12bus.yaml --out run
    """
    start = time.perf_counter()
    case = _balanced_case(case_path, f_hz)
    if case is None:
        balanced_only = {"--tol": tol != defaults.PF_TOL_PU, "--max-iter": max_iter != defaults.PF_MAX_ITER,
                         "-v": verbose, "--enforce-q-lims": enforce_q_lims, "--init": init != defaults.PF_INIT,
                         "--f-hz": f_hz is not None}  # fmt: skip
        given = [name for name, set_ in balanced_only.items() if set_]
        if given:
            raise click.UsageError(
                f"{', '.join(given)}: for balanced YAML and MATPOWER cases, not OpenDSS scripts or unbalanced cases"
            )
        _solve_feeder(case_path, as_json, out_dir, plot_dir, vuf_limit_pct, force)
        return
    if plot_dir is not None:
        raise click.UsageError(
            "--plot: for OpenDSS scripts and unbalanced cases (the voltage profile along a feeder), "
            "not balanced YAML or MATPOWER cases"
        )
    from mgflow.pf.solve import solve as plain_solve
    from mgflow.pf.solve import solve_with_q_limits
    from mgflow.report.files import write_files
    from mgflow.report.text import summary
    from mgflow.results import to_json

    out = _output(out_dir, "--out", "solve", force)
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
                        "status": "not_converged",
                        "converged": False,
                        "iterations": error.iterations,
                        "mismatch_history": error.mismatch_history,
                        "worst_equation": error.worst_equation,
                        "worst_mismatch": error.worst_mismatch,
                        "message": str(error),
                    }
                )
            )
        raise
    result = replace(result, timings_s={"load": loaded - start, **result.timings_s})
    click.echo(result.to_json() if as_json else summary(result, str(case_path), case.base))
    write_files(out, result.files)
    _finish(out)


def _balanced_case(case_path: Path, f_hz: float | None) -> Case | None:
    """The balanced case of CASE; None for an OpenDSS script or a YAML case with unbalanced keys
    (the balanced reader's own refusal, so the file is read once), solved in phase coordinates."""
    if case_path.suffix.lower() == ".dss":
        return None
    try:
        return _load(case_path, f_hz)
    except UnbalancedCaseError:
        return None


def _solve_feeder(
    case_path: Path, as_json: bool, out_dir: Path | None, plot_dir: Path | None, vuf_limit_pct: float, force: bool
) -> None:
    from mgflow.report.files import write_files
    from mgflow.report.unbalanced_text import unbalanced_summary
    from mgflow.unbalanced.feeder import solve_feeder

    out, plots = _outputs(out_dir, plot_dir, "solve", force)
    result = solve_feeder(case_path, vuf_limit_pct)
    click.echo(result.to_json() if as_json else unbalanced_summary(result, str(case_path)))
    write_files(out, result.files)
    if plots is not None:
        from mgflow.report.feeder_plot import plot_feeder_profile

        plot_feeder_profile(result, plots)
    _finish(out, plots)


@main.command()
@click.argument("feeder_path", metavar="FEEDER", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--to",
    "to_path",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="The YAML case to write; tables of more than 40 rows go to <stem>.<table>.csv beside it.",
)
@click.option("--force", is_flag=True, help="Replace the files of an earlier conversion.")
@_report_errors
def convert(feeder_path: Path, to_path: Path, force: bool) -> None:
    """Write the circuit of an OpenDSS script (FEEDER.dss, as mgflow solve reads it), or of an
    unbalanced YAML case composed on one (network:, disable:, units), as one unbalanced YAML
    case, self-contained, that solves to the same answer. An element the YAML case cannot hold
    yet is refused by name (exit 2), never dropped.

    Exit codes: 0 written; 2 bad input (the script, or an element that cannot be written);
    6 the files cannot be written.

    Example: mgflow convert cases/opendss/13Bus/IEEE13Nodeckt.dss --to ieee13/case.yaml
    """
    from mgflow.case.unbalanced_writer import planned_files, write_case
    from mgflow.unbalanced.feeder import read_circuit

    if feeder_path.suffix.lower() not in (".dss", ".yaml", ".yml"):
        raise CaseError("mgflow convert reads an OpenDSS script (.dss) or an unbalanced YAML case", str(feeder_path))
    if to_path.suffix.lower() not in (".yaml", ".yml"):
        raise click.BadParameter(f"{to_path}: the case to write is a .yaml file", param_hint="--to")
    circuit, notes = read_circuit(feeder_path)
    existing = [p for p in planned_files(circuit, to_path) if p.exists()]
    if existing and not force:
        raise click.UsageError(f"{', '.join(map(str, existing))} exist(s); --force replaces them")
    for note in notes:
        click.echo(f"note: {note}", err=True)
    written = write_case(circuit, to_path)
    click.echo(f"wrote {', '.join(str(p) for p in written)}", err=True)


@main.command("format")
def format_reference() -> None:
    """Print the case-format reference (derived from the schema).

    Exit code: 0.

    Example: mgflow format > case-reference.md
    """
    from mgflow.case.docs import reference

    click.echo(reference())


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
@click.option(
    "--write-case",
    "case_out",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write the case with the optimal settings (YAML, ready for simulate, modes).",
)
@click.option(
    "--write-cases",
    "cases_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="With --profile: one case with each step's optimal settings, <step>.yaml.",
)
@click.option("--no-stability-check", is_flag=True, help="Do not compute the rightmost mode of each optimum.")
@click.option("--resume", is_flag=True, help="With --profile and --out: keep the steps already in profile.csv.")
@_FORCE
@_F_HZ
@_report_errors
def opf(
    case_path: Path,
    profile_path: Path | None,
    out_dir: Path | None,
    as_json: bool,
    plot_dir: Path | None,
    case_out: Path | None,
    cases_dir: Path | None,
    no_stability_check: bool,
    resume: bool,
    force: bool,
    f_hz: float | None,
) -> None:
    """Extended optimal power flow: droop gains and set-points of every droop unit.

    With --profile, one EOPF per row of the CSV (a step label column, then <id>.<key>
    columns of loads and capacities), each warm-started from the last; with --out each
    step's row is appended to profile.csv as it is solved, and --resume finishes a run
    that was killed.

    Exit codes: 0 optimal (every step of a profile); 3 infeasible or solver failure;
    2 bad input; 6 --out/--plot cannot be written.

    Example: mgflow opf cases/lab_3dg.yaml --profile cases/profiles/lab_day.csv --out day
    """
    from mgflow.case.steps import Step
    from mgflow.report.files import write_files
    from mgflow.report.text import opf_summary, profile_summary
    from mgflow.studies.profile import read_profile

    _check_opf_options(profile_path, out_dir, case_out, cases_dir, resume)
    case = _load(case_path, f_hz)
    out, plots = _outputs(out_dir, plot_dir, "opf", force)
    written_cases = _output(cases_dir, "--write-cases", "opf", force)
    if case_out is not None:
        from mgflow.streamed import check_writable

        check_writable(case_out.parent, "--write-case")
    steps = read_profile(profile_path, case) if profile_path else [Step("case", ())]
    run = _run_opf_steps(case, steps, profile_path is not None, out, resume, not no_stability_check)
    ok = run.status == "completed"
    if profile_path is None:
        result = run.single()
        write_files(out, result.files)
        click.echo(result.to_json() if as_json else opf_summary(case, result, run.rows[0], str(case_path)))
    else:
        write_files(out, run.files)
        click.echo(run.to_json() if as_json else profile_summary(run, str(case_path), str(profile_path)))
    for index, step_result in enumerate(run.results):
        for warning in step_result.warnings if step_result is not None else ():
            click.echo(f"warning: {'' if profile_path is None else f'step {steps[index].label}: '}{warning}", err=True)
    if plots is not None:
        from mgflow.report.plots import plot_profile

        plot_profile(case, run, plots)
    if case_out is not None or written_cases is not None:
        _write_optimal_cases(case, steps, run, case_out, written_cases)
    _finish(out, plots, written_cases)
    if not ok:
        failed = run.summary["failed"]
        raise InfeasibleError(
            "; ".join(f"step {f['step']}: {f['status']}: {f['message']}" for f in failed[:5])
            + (f"; and {len(failed) - 5} more steps" if len(failed) > 5 else "")
        )


def _check_opf_options(
    profile_path: Path | None, out_dir: Path | None, case_out: Path | None, cases_dir: Path | None, resume: bool
) -> None:
    """The combinations of opf's options that mean nothing, refused before any work."""
    if cases_dir is not None and profile_path is None:
        raise click.UsageError("--write-cases writes one case per step of a --profile; for one case: --write-case")
    if case_out is not None and profile_path is not None:
        raise click.UsageError("with --profile, --write-cases DIR writes one case per step")
    if resume and (profile_path is None or out_dir is None):
        raise click.UsageError(
            "--resume finishes the profile.csv of an earlier --profile run: give --profile and --out"
        )


def _run_opf_steps(case: Case, steps: Any, profiled: bool, out: Any, resume: bool, check: bool) -> Any:
    """The EOPF of every step; a --profile run's rows streamed to profile.csv in ``out`` as
    they are solved, with the rows of an earlier run kept on resume."""
    from mgflow.opf.run import profile_columns, run_profile

    with contextlib.ExitStack() as stack:
        bar = stack.enter_context(_progress(len(steps) if profiled else 0, "EOPF steps"))
        done: dict[str, Any] = {}
        on_row = None
        if out is not None and profiled:
            from mgflow.streamed import append_rows

            path = out.stream("profile.csv")
            done, on_row = append_rows(stack, path, profile_columns(case, steps), "step", resume)
        return run_profile(
            case, steps, on_step=lambda i, label: bar.update(1), stability_check=check, done=done, on_row=on_row
        )


def _write_optimal_cases(case: Case, steps: Any, run: Any, case_out: Path | None, written_cases: Any) -> None:
    """--write-case's file, or --write-cases' one per optimal step (named by its label)."""
    from mgflow.opf.run import optimal_cases
    from mgflow.report.output import write_file

    for label, text in optimal_cases(case, steps, run.results):
        if written_cases is not None:
            written_cases.write_text(re.sub(r"[^A-Za-z0-9_.-]", "_", label) + ".yaml", text)
        elif case_out is not None:
            write_file(case_out, text, "--write-case")
            click.echo(f"wrote {case_out}", err=True)


@main.command()
@click.argument("result_path", metavar="RESULT.json", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("case_path", metavar="CASE", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the summary.")
@_F_HZ
@_report_errors
def check(result_path: Path, case_path: Path, as_json: bool, f_hz: float | None) -> None:
    """Recompute an EOPF result's operating point, constraints and objective with the
    Newton power flow.

    Exit codes: 0 it holds to 1e-6 p.u.; 1 it does not; 2 bad input (the result file or
    the case, named).

    Example: mgflow opf cases/lab_3dg.yaml --out r && mgflow check r/result.json cases/lab_3dg.yaml
    """
    from mgflow.opf.optimize import check_result
    from mgflow.opf.result_file import load_result
    from mgflow.report.text import check_summary
    from mgflow.results import to_json

    case = _load(case_path, f_hz)
    reported = load_result(result_path, case)
    report = check_result(reported, case)
    click.echo(to_json(report) if as_json else check_summary(report, str(result_path), str(case_path)))
    if not report["passed"]:
        raise CheckFailedError(f"{result_path} does not hold: {'; '.join(report['problems'])}")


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
@click.option("--tol", type=POSITIVE, default=defaults.PF_TOL_PU, show_default=True, help="Newton tolerance, p.u.")
@_cap_option(SWEEP_POINTS, "Refuse longer sweeps.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (summary and points) on stdout.")
@_FORCE
@_F_HZ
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
    max_points: int,
    as_json: bool,
    force: bool,
    f_hz: float | None,
) -> None:
    """Load sweep, optionally against droop control and up to the loadability limit.

    P = P0 (1 + lambda) at the load's power factor (thesis eq. 2.48-2.49).

    Exit codes: 0 done; 1 --to-limit found no nose (the sweep's outputs are still
    written); 4 with --fail-on limits when a limit is crossed; 2 bad input; 6 --out/--plot
    cannot be written.

    Example: mgflow sweep cases/hierarchical_12bus.yaml --all-loads --lambda 0:1:0.1 --to-limit
    """
    from mgflow.report.files import write_files
    from mgflow.report.text import sweep_summary
    from mgflow.studies.sweep_study import parse_lambdas, run_sweep_study

    if bool(loads) == all_loads:
        raise click.UsageError("give either --load ID[,ID...] or --all-loads")
    lambdas = parse_lambdas(lam, max_points)
    case = _load(case_path, f_hz)
    pv_plot = _pv_buses(case, pv_buses, to_limit)
    out, plots = _outputs(out_dir, plot_dir, "sweep", force)
    load_ids = None if all_loads else list(_names(loads, "--load") or ())
    labels = ["hierarchical", "droop"] if compare else ["case"]
    with contextlib.ExitStack() as stack:
        bars = {label: stack.enter_context(_progress(len(lambdas), f"sweep ({label})")) for label in labels}
        study = run_sweep_study(
            case,
            lambdas,
            load_ids,
            compare=bool(compare),
            to_limit=to_limit,
            tol=tol,
            on_point=lambda label, index, point: bars[label].update(1),
        )
    click.echo(study.to_json() if as_json else sweep_summary(study, str(case_path)))
    write_files(out, study.files)
    if plots is not None:
        from mgflow.report.plots import plot_sweep_study

        plot_sweep_study(study, pv_plot, plots)
    _finish(out, plots)
    if fail_on == "limits" and study.violations:
        first = study.violations[0]
        raise LimitsCrossedError(f"{len(study.violations)} (first at lambda {first.lam:g})")
    if study.limit_error is not None:
        raise ConvergenceError(f"loadability limit not found: {study.limit_error}")


def _pv_buses(case: Case, pv_buses: str | None, to_limit: bool) -> list[str]:
    """The buses of the P-V plot: --pv-buses' (each a bus of the case), or every bus."""
    bus_ids = [b["id"] for b in case.buses]
    chosen = list(_names(pv_buses, "--pv-buses") or bus_ids)
    for bus in chosen:
        if bus not in bus_ids:
            raise CaseError(f"--pv-buses: unknown bus {bus!r}", case.source, "buses", bus)
    if pv_buses and not to_limit:
        click.echo("note: --pv-buses is ignored without --to-limit (it chooses the buses of the P-V plot)", err=True)
    return chosen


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
    help="Results CSV: a file, not a directory (rows appended as they finish).",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=defaults.BATCH_WORKERS,
    show_default=True,
    help="Local worker processes.",
)
@click.option("--scheduler", help="Address of a Dask distributed scheduler (tcp://host:port).")
@click.option("--opf", "use_opf", is_flag=True, help="EOPF per scenario instead of a power flow.")
@click.option("--resume", is_flag=True, help="Skip the scenarios already in --out.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object on stdout.")
@_F_HZ
@_report_errors
def batch(
    case_path: Path,
    scenarios_path: Path,
    out_path: Path,
    workers: int,
    scheduler: str | None,
    use_opf: bool,
    resume: bool,
    as_json: bool,
    f_hz: float | None,
) -> None:
    """Power flow (or EOPF) of every scenario of a CSV, locally or on a Dask cluster.

    Exit codes: 0 every scenario solved; 1 some failed (recorded in --out); 2 bad input
    (also: --out is being written by another batch); 6 the scheduler cannot be reached
    or dask is not installed.

    Example: mgflow batch cases/lab_3dg.yaml --scenarios cases/profiles/lab_day.csv --out lab.csv --workers 2
    """
    from mgflow.studies.batch import run_batch
    from mgflow.studies.profile import read_profile

    case = _load(case_path, f_hz)
    steps = read_profile(scenarios_path, case, check_steps=False)
    with _progress(len(steps), "batch") as bar:
        summary = run_batch(
            case, steps, out_path, opf=use_opf, workers=workers, scheduler=scheduler, resume=resume, on_rows=bar.update
        )
    failed = sum(summary.failed.values())
    if as_json:
        from mgflow.results import to_json

        click.echo(to_json(summary.to_dict()))
    else:
        from mgflow.report.text import batch_summary

        click.echo(batch_summary(summary))
    if failed:
        raise CheckFailedError(f"{failed} scenarios did not solve; their rows in {summary.output} say why")


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--t-end", "t_end", type=POSITIVE, required=True, help="End time, s.")
@click.option(
    "--events", "events_path", type=click.Path(exists=True, dir_okay=False, path_type=Path), help="Events (YAML)."
)
@click.option(
    "--init",
    type=click.Choice(["pf", "flat"]),
    default=defaults.SIMULATE_INIT,
    show_default=True,
    help="Start at the power-flow solution (an equilibrium) or at the energised flat point.",
)
@click.option("--dt-out", type=POSITIVE, default=defaults.SIMULATE_DT_OUT_S, show_default=True, help="Output step, s.")
@click.option(
    "--rtol",
    type=POSITIVE,
    default=defaults.SIMULATE_RTOL,
    show_default=True,
    help="Relative tolerance of the integrator (IDAS); the absolute one is 1e-10 p.u.",
)
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), help="Write timeseries.csv here.")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path), help="Write PNG figures here.")
@_cap_option(SIMULATE_ROWS, "Refuse runs whose output would have more rows (t-end / dt-out).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (the summary) on stdout.")
@_FORCE
@_F_HZ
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
    max_rows: int,
    as_json: bool,
    force: bool,
    f_hz: float | None,
) -> None:
    """Time-domain simulation of the averaged model of CASE (IDAS, BDF with exact Jacobian).

    Exit codes: 0 done; 1 the integration failed; 2 bad input; 6 --out/--plot cannot be
    written.

    Example: mgflow simulate cases/hierarchical_12bus.yaml --t-end 2
    --events cases/events/load_step_12bus.yaml --plot fig
    """

    from mgflow.dynamics.builder import build_model
    from mgflow.dynamics.events import injected_nodes, read_events
    from mgflow.dynamics.simulate import simulate as run_simulation
    from mgflow.dynamics.simulate import simulation_notes
    from mgflow.report.files import write_files

    SIMULATE_ROWS.check(t_end / dt_out, f"--t-end {t_end:g} s at --dt-out {dt_out:g} s", "a larger --dt-out", max_rows)
    case = _load(case_path, f_hz)
    events = read_events(events_path) if events_path is not None else []
    out, plots = _outputs(out_dir, plot_dir, "simulate", force)
    model = build_model(case, injected=injected_nodes(events))
    net = model.net
    for note in simulation_notes(model, events, t_end, init):
        click.echo(f"note: {note}", err=True)

    def progress(t: float, steps: int) -> None:
        if sys.stderr.isatty():
            click.echo(f"t = {t:8.3f} s of {t_end:g}  ({steps} steps)", err=True)

    sim = run_simulation(model, t_end, events=events, init=init, dt_out_s=dt_out, rtol=rtol, on_progress=progress)
    columns = sim.table()
    summary = sim.to_dict()
    if as_json:
        from mgflow.results import to_json

        click.echo(to_json(summary))
    else:
        from mgflow.report.text import simulation_summary

        click.echo(simulation_summary(sim, summary, str(case_path), t_end, init))
    for warning in summary["warnings"]:
        click.echo(f"warning: {warning}", err=True)
    write_files(out, sim.files)
    if plots is not None:
        from mgflow.report.plots import plot_simulation

        buses = list(case.opf_settings["pcc"])
        marks = [(e.t_s, e.describe().split(": ", 1)[-1]) for e in sim.events]
        plot_simulation(columns, buses, list(net.units.ids), plots, marks, net.omega_nom_rad_s / (2 * math.pi))
    _finish(out, plots)


def _progress(length: int, label: str) -> Any:
    """A progress bar on a terminal only (piped output stays clean), and none for one step."""
    if length > 1 and sys.stderr.isatty():
        return click.progressbar(length=length, label=label, file=sys.stderr, show_pos=True)
    return contextlib.nullcontext(_NoBar())


class _NoBar:
    def update(self, count: int) -> None:
        """Nothing to show."""


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the table.")
@click.option("--t-max", type=POSITIVE, default=defaults.VALIDATE_T_MAX_S, show_default=True, help="Give up after, s.")
@_F_HZ
@_report_errors
def validate(case_path: Path, as_json: bool, t_max: float, f_hz: float | None) -> None:
    """The power flow of CASE against the steady state of its simulated averaged model.

    Exit codes: 0 within the tolerances; 1 not within them or no steady state; 2 bad input.

    Example: mgflow validate cases/lab_3dg.yaml --json
    """
    from mgflow.dynamics.validate import validate as run_validation
    from mgflow.report.text import validation_summary
    from mgflow.results import to_json

    case = _load(case_path, f_hz)
    result = run_validation(case, t_max_s=t_max)
    click.echo(to_json(result.to_dict()) if as_json else validation_summary(result, str(case_path)))
    if not result.passed:
        raise CheckFailedError("the power flow and the simulated steady state differ beyond the tolerances")


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--count", type=click.IntRange(min=1), default=10, show_default=True, help="Modes to list.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the table.")
@click.option(
    "--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path), help="Write eigenvalues.png here."
)
@_FORCE
@_F_HZ
@_report_errors
def modes(case_path: Path, count: int, as_json: bool, plot_dir: Path | None, force: bool, f_hz: float | None) -> None:
    """Small-signal modes of CASE at its power-flow operating point.

    Exit codes: 0 stable; 5 unstable; 1 no power-flow solution; 2 bad input; 6 --plot
    cannot be written.

    Example: mgflow modes cases/droop_12bus.yaml --count 5 --plot fig
    """
    from mgflow.dynamics.builder import build_model
    from mgflow.dynamics.modes import operating_point_modes, why_unstable
    from mgflow.report.text import modes_summary
    from mgflow.results import to_json

    case = _load(case_path, f_hz)
    plots = _output(plot_dir, "--plot", "modes", force)
    model = build_model(case)
    result = operating_point_modes(model)
    if as_json:
        click.echo(to_json(result.to_dict(count)))
    else:
        click.echo(modes_summary(result, case.name, str(case_path), count))
    if plots is not None:
        from mgflow.report.plots import plot_eigenvalues

        plot_eigenvalues(result.eigenvalues, f"Eigenvalues of {case.name or case_path}", plots)
    _finish(plots)
    if result.status == "unstable":
        raise UnstableError(why_unstable(result, model))


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--init",
    default=defaults.PSS_INIT,
    show_default=True,
    help="Start: pf (power flow), flat, or cycles:N (N periods from flat).",
)
@click.option("--tol", type=POSITIVE, default=defaults.PSS_TOL_PU, show_default=True, help="max |P(x0) - x0|, p.u.")
@click.option(
    "--max-iter",
    type=click.IntRange(min=1),
    default=defaults.PSS_MAX_ITER,
    show_default=True,
    help="Newton iterations.",
)
@click.option(
    "--floquet",
    "floquet_count",
    type=click.IntRange(min=1),
    default=defaults.FLOQUET_COUNT,
    show_default=True,
    help="Floquet multipliers to compute (largest modulus).",
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the summary.")
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Write pss.json, waveforms.csv and spectrum.csv here.",
)
@click.option(
    "--waveforms",
    "waveform_rows",
    type=click.Choice(["decimated", "full"]),
    default="decimated",
    show_default=True,
    help="waveforms.csv (with --out): decimated, 10 samples a carrier period (at least 200 a period) of the "
    "orbit's step ends; or full, every step end.",
)
@click.option(
    "--plot",
    "plot_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Write currents.png, floquet.png, spectrum.png and convergence.png here (methods.png with --compare-methods).",
)
@click.option(
    "--method",
    default=defaults.PSS_METHOD,
    show_default=True,
    help="How Newton gets the transition matrix: newton-krylov, at, nd, ad, end, dee, fd, bf, or all "
    "(as --compare-methods).",
)
@click.option(
    "--compare-methods",
    is_flag=True,
    help="Run every method from the same start; print and write (--out) methods.csv and methods.json.",
)
@_cap_option(PSS_CYCLES, "The most periods to integrate: brute force's (bf) and --init cycles:N's.")
@_cap_option(
    PSS_CARRIER_STEPS,
    "Refuse a switched period map with more RK4 steps a carrier period (each is C code to build and compile).",
)
@_cap_option(PSS_STATE_STEPS, "Refuse a period map with more RK4 steps x carriers x states a period.")
@click.option(
    "--workers", type=click.IntRange(min=1), help="Local worker processes for the methods' independent tasks."
)
@click.option("--scheduler", help="Address of a Dask distributed scheduler (tcp://host:port) for those tasks.")
@_FORCE
@_F_HZ
@_report_errors
def pss(
    case_path: Path,
    init: str,
    tol: float,
    max_iter: int,
    floquet_count: int,
    as_json: bool,
    out_dir: Path | None,
    waveform_rows: str,
    plot_dir: Path | None,
    method: str,
    compare_methods: bool,
    max_cycles: int,
    max_carrier_steps: int,
    max_state_steps: int,
    workers: int | None,
    scheduler: str | None,
    force: bool,
    f_hz: float | None,
) -> None:
    """Periodic steady state of CASE with its converters' switching: Newton shooting on the
    period map, Floquet multipliers, harmonics.

    Exit codes: 0 stable orbit (with --compare-methods: every method converged); 5
    unstable orbit (still reported); 1 Newton did not converge (some method did not); 2
    bad input (also: end on a case without half-wave symmetry; a period map above
    --max-carrier-steps or --max-state-steps, or cycles:N above --max-cycles, refused
    before it is built); 6 an output cannot be written, no C compiler, or the scheduler
    cannot be reached.

    Example: mgflow pss cases/pss_3dg.yaml --plot fig
    """
    started = time.perf_counter()
    from mgflow.cluster import check_scheduler_address
    from mgflow.periodic.run import MapCaps, start_cycles
    from mgflow.periodic.run import pss as run_pss

    if scheduler is not None:
        check_scheduler_address(scheduler)
    cycles = start_cycles(init, max_cycles)
    caps = MapCaps(max_carrier_steps, max_state_steps)
    case = _load(case_path, f_hz)
    if compare_methods or method == "all":
        _compare(
            case,
            case_path,
            init,
            tol,
            max_iter,
            max_cycles,
            caps,
            workers,
            scheduler,
            as_json,
            out_dir,
            plot_dir,
            force,
        )
        return
    out, plots = _outputs(out_dir, plot_dir, "pss", force)
    # the periods integrated one after another: cycles:N's, then brute force's (at most)
    periods = (cycles or 0) + (max_cycles + 1 if method == "bf" else 0)
    with _progress(periods, "periods integrated") as bar:
        result = run_pss(
            case,
            init=init,
            tol=tol,
            max_iter=max_iter,
            floquet_count=floquet_count,
            method=method,
            workers=workers,
            scheduler=scheduler,
            max_cycles=max_cycles,
            caps=caps,
            on_cycle=lambda done, total: bar.update(1),
        )
    _report_pss(result, str(case_path), out, plots, as_json, waveform_rows == "full", started)


def _report_pss(
    result: Any, source: str, out: Any, plots: Any, as_json: bool, full_waveforms: bool, started: float
) -> None:
    """pss's summary or JSON, its files and figures, and last its time line (the writing
    included, ``started`` at the command's start); an unstable orbit exits 5 after them."""
    from mgflow.report.files import write_files
    from mgflow.report.text import pss_summary, pss_time_line

    click.echo(result.to_json() if as_json else pss_summary(result, source))
    writing = time.perf_counter()
    write_files(out, lambda: result.files(full_waveforms=full_waveforms))
    if plots is not None:
        from mgflow.report.plots import plot_pss

        plot_pss(result, plots)
    _finish(out, plots)
    if not as_json:
        written_s = time.perf_counter() - writing if out is not None or plots is not None else None
        click.echo("\n" + pss_time_line(result, written_s, time.perf_counter() - started))
    if result.status == "unstable":
        from mgflow.dynamics.stability import growing_multipliers

        raise UnstableError(
            f"the orbit's largest Floquet multiplier has |mu| = {result.max_abs_multiplier:.6f} "
            f"({growing_multipliers(result.multipliers, result.period_s)})"
        )


def _compare(
    case: Any,
    case_path: Path,
    init: str,
    tol: float,
    max_iter: int,
    max_cycles: int,
    caps: Any,
    workers: int | None,
    scheduler: str | None,
    as_json: bool,
    out_dir: Path | None,
    plot_dir: Path | None,
    force: bool,
) -> None:
    from mgflow.periodic.compare import compare_methods
    from mgflow.report.files import write_files
    from mgflow.report.text import methods_summary
    from mgflow.results import to_json

    out, plots = _outputs(out_dir, plot_dir, "pss", force)

    def progress(partial: Any) -> None:
        run = partial.runs[-1]
        state = f"converged in {run.time_s:.3f} s" if run.converged else "did not converge"
        click.echo(f"  {run.method}: {state} ({len(partial.pending)} methods to go)", err=True)
        if out is not None:  # what is done so far survives a run killed in a later method
            out.checkpoint("methods.json", to_json(partial.to_dict()))

    comparison = compare_methods(case, init, tol, max_iter, workers, scheduler, max_cycles, on_run=progress, caps=caps)
    click.echo(comparison.to_json() if as_json else methods_summary(comparison, str(case_path)))
    write_files(out, comparison.files)
    if plots is not None:
        from mgflow.report.plots import plot_methods

        plot_methods(comparison, plots)
    _finish(out, plots)
    if comparison.status != "completed":
        failed = [run.method for run in comparison.runs if not run.converged]
        raise ConvergenceError(f"methods that did not reach {tol:g}: {', '.join(failed)} (their reasons above)")


@main.command()
@click.argument("case_path", metavar="CASE", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--bus", "buses", help="Buses (or filter nodes, <unit>.c) to scan, comma-separated; default every node.")
@click.option(
    "--f-min",
    "f_min_hz",
    type=POSITIVE,
    default=defaults.SCAN_F_MIN_HZ,
    show_default=True,
    help="Lowest frequency, Hz.",
)
@click.option(
    "--f-max",
    "f_max_hz",
    type=POSITIVE,
    default=defaults.SCAN_F_MAX_HZ,
    show_default=True,
    help="Highest frequency, Hz.",
)
@click.option(
    "--points",
    type=click.IntRange(min=3),
    default=defaults.SCAN_POINTS,
    show_default=True,
    help="Logarithmic grid points.",
)
@click.option(
    "--units",
    type=click.Choice(["passive", "closed-loop"]),
    default=defaults.SCAN_UNITS,
    show_default=True,
    help="The units as their LC filters with the bridge shorted (passive), or the whole averaged model "
    "linearised with every loop active (closed-loop: positive- and negative-sequence).",
)
@click.option(
    "--power-loads",
    type=click.Choice(["impedance", "admittance"]),
    help="Power loads as the series R-L (R-C) that draws their power (impedance, the passive default) or as "
    "conj(S)/|V|^2 on the space vector at every frequency, as the time-domain and switched models carry them "
    "(admittance, closed-loop's).",
)
@click.option(
    "--band-tol-pct",
    type=POSITIVE,
    default=100.0 * defaults.SCAN_BAND_TOLERANCE,
    show_default=True,
    help="Warn for a resonance within this of a switching band's order.",
)
@click.option(
    "--transfer",
    "transfer_pairs",
    help="Transfer impedances too, as FROM:TO pairs comma-separated (the voltage at TO for a current into FROM).",
)
@click.option(
    "--harmonics",
    is_flag=True,
    help="Also predict each bus's switching harmonics (each converter's SPWM sidebands behind its filter).",
)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout instead of the summary.")
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Write impedance.csv, resonances.csv and scan.json here (harmonics.csv with --harmonics).",
)
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path), help="Write impedance.png here.")
@_cap_option(SCAN_ENTRIES, "Refuse a scan whose admittance matrices have more entries (points x nodes^2).")
@_FORCE
@_F_HZ
@_report_errors
def scan(
    case_path: Path,
    buses: str | None,
    f_min_hz: float,
    f_max_hz: float,
    points: int,
    units: str,
    power_loads: str | None,
    band_tol_pct: float,
    transfer_pairs: str | None,
    harmonics: bool,
    as_json: bool,
    out_dir: Path | None,
    plot_dir: Path | None,
    max_entries: int,
    force: bool,
    f_hz: float | None,
) -> None:
    """Driving-point impedance scan of CASE: |Z(f)| and phase at its buses, the parallel and
    series resonances (refined, with their quality factors), and a warning for each near a
    converter's switching harmonics (m_f +- 2, m_f +- 4, 2 m_f +- 1, ...).

    Exit codes: 0 scanned (warnings included); 2 bad input (also: more than --max-entries
    matrix entries); 1 the power flow for the loads' impedances did not converge; 6 an
    output cannot be written.

    Example: mgflow scan cases/resonance_3dg.yaml --bus N1 --plot fig
    """
    from mgflow.report.files import write_files
    from mgflow.report.text import scan_summary
    from mgflow.scan.run import scan as run_scan

    case = _load(case_path, f_hz)
    out, plots = _outputs(out_dir, plot_dir, "scan", force)
    chosen = _names(buses, "--bus")
    transfer = tuple(_pair(item) for item in _names(transfer_pairs, "--transfer") or ())
    result = run_scan(
        case,
        chosen,
        f_min_hz,
        f_max_hz,
        points,
        units,
        band_tol_pct / 100.0,
        harmonics,
        transfer,
        power_loads,
        max_entries=max_entries,
    )
    click.echo(result.to_json() if as_json else scan_summary(result, str(case_path)))
    write_files(out, result.files)
    if plots is not None:
        from mgflow.report.plots import plot_scan

        plot_scan(result, plots)
    _finish(out, plots)


def _pair(item: str) -> tuple[str, str]:
    parts = [p.strip() for p in item.split(":")]
    if len(parts) != 2 or not all(parts):
        raise click.BadParameter(f"expected FROM:TO, got {item!r}", param_hint="--transfer")
    return parts[0], parts[1]
