"""The ``mgflow`` command. The only place that turns errors into exit codes and messages.

Exit codes: 0 success, 1 no convergence, 2 bad input.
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
@_report_errors
def solve(case_path: Path, as_json: bool, out_dir: Path | None, tol: float, max_iter: int, verbose: bool) -> None:
    """Newton-Raphson power flow of CASE (a YAML case or a MATPOWER .m file)."""
    from mgflow.case.reader import load_case
    from mgflow.pf.solve import solve as solve_case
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
        result = solve_case(case, tol=tol, max_iter=max_iter, on_iteration=progress if verbose else None)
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
