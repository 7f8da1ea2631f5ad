"""Every default of a command-line option is the library's default it stands for.

The command line and the studies' signatures read their defaults from ``mgflow.defaults``
(the command line cannot import the studies: ``mgflow solve`` and ``--help`` stay light); each
option's default is compared here with the signature of the function it is passed to, so an
option that shows another constant than its parameter's fails, and an option given a default
that stands for no library parameter must be listed as the command's own.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import click
import pytest

from mgflow.bounds import SIMULATE_ROWS
from mgflow.cli import main
from mgflow.dynamics.simulate import simulate
from mgflow.dynamics.validate import validate
from mgflow.periodic.compare import compare_methods
from mgflow.periodic.run import MapCaps, pss
from mgflow.pf.solve import solve  # solve_with_q_limits passes its options to solve
from mgflow.scan.run import scan
from mgflow.studies.batch import run_batch
from mgflow.studies.sweep_study import parse_lambdas, run_sweep_study
from mgflow.unbalanced.feeder import solve_feeder


def _identity(value: Any) -> Any:
    return value


def _percent(value: float) -> float:
    return value / 100.0


def _caps(name: str) -> Any:
    return getattr(MapCaps(), name)


# (command, option's parameter name) -> the library parameters it is passed to, each as
# (function, parameter, how the command converts the option's value).
STANDS_FOR: dict[tuple[str, str], list[tuple[Callable[..., Any], str, Callable[[Any], Any]]]] = {
    ("solve", "tol"): [(solve, "tol", _identity)],
    ("solve", "max_iter"): [(solve, "max_iter", _identity)],
    ("solve", "init"): [(solve, "init", _identity)],
    ("solve", "vuf_limit_pct"): [(solve_feeder, "vuf_limit_pct", _identity)],
    ("sweep", "tol"): [(run_sweep_study, "tol", _identity)],
    ("sweep", "max_points"): [(parse_lambdas, "max_points", _identity)],
    ("batch", "workers"): [(run_batch, "workers", _identity)],
    ("simulate", "init"): [(simulate, "init", _identity)],
    ("simulate", "dt_out"): [(simulate, "dt_out_s", _identity)],
    ("simulate", "rtol"): [(simulate, "rtol", _identity)],
    ("validate", "t_max"): [(validate, "t_max_s", _identity)],
    ("pss", "init"): [(pss, "init", _identity), (compare_methods, "init", _identity)],
    ("pss", "tol"): [(pss, "tol", _identity), (compare_methods, "tol", _identity)],
    ("pss", "max_iter"): [(pss, "max_iter", _identity), (compare_methods, "max_iter", _identity)],
    ("pss", "floquet_count"): [(pss, "floquet_count", _identity)],
    ("pss", "method"): [(pss, "method", _identity)],
    ("pss", "max_cycles"): [(pss, "max_cycles", _identity), (compare_methods, "max_cycles", _identity)],
    ("scan", "f_min_hz"): [(scan, "f_min_hz", _identity)],
    ("scan", "f_max_hz"): [(scan, "f_max_hz", _identity)],
    ("scan", "points"): [(scan, "points", _identity)],
    ("scan", "units"): [(scan, "units", _identity)],
    ("scan", "band_tol_pct"): [(scan, "band_tolerance", _percent)],
    ("scan", "max_entries"): [(scan, "max_entries", _identity)],
}

# (command, option) -> the MapCaps field it fills (the caps pss and compare_methods take as one).
CAPS = {("pss", "max_carrier_steps"): "carrier_steps", ("pss", "max_state_steps"): "state_steps"}

# (command, option) -> the cap of mgflow.bounds it raises, checked by the command itself.
BOUNDS = {("simulate", "max_rows"): SIMULATE_ROWS}

# Defaults that are the command's own choice, standing for no library parameter.
COMMAND_ONLY = {
    ("modes", "count"),  # how many modes the table lists; the library's Modes lists all
    ("pss", "waveform_rows"),  # which rows of the orbit waveforms.csv takes
}


def _defaults() -> dict[tuple[str, str], Any]:
    """Every option of every command whose default is a value (not a flag, not absent)."""
    found = {}
    for name, command in main.commands.items():
        for param in command.params:
            valued = param.default not in (None, ()) and param.default is not click.core.UNSET
            if isinstance(param, click.Option) and not param.is_flag and valued:
                found[(name, param.name)] = param.default
    return found


def test_every_option_default_is_listed_here():
    """A new option with a default joins STANDS_FOR (or COMMAND_ONLY), so its default is checked."""
    assert set(_defaults()) == set(STANDS_FOR) | set(CAPS) | set(BOUNDS) | COMMAND_ONLY


@pytest.mark.parametrize("key", sorted(STANDS_FOR), ids=lambda key: f"{key[0]}--{key[1]}")
def test_option_default_is_the_library_default(key):
    default = _defaults()[key]
    for function, parameter, convert in STANDS_FOR[key]:
        library = inspect.signature(function).parameters[parameter].default
        assert convert(default) == library, f"mgflow {key[0]} {key[1]}: {default!r} against {function.__name__}"


@pytest.mark.parametrize("key", sorted(CAPS), ids=lambda key: f"{key[0]}--{key[1]}")
def test_cap_option_default_is_the_map_caps_default(key):
    assert _defaults()[key] == _caps(CAPS[key])
    for function in (pss, compare_methods):
        assert inspect.signature(function).parameters["caps"].default == MapCaps()


def test_bounds_option_default_is_the_cap():
    for key, cap in BOUNDS.items():
        assert _defaults()[key] == cap.default
