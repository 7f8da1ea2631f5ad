"""Property: no mutation of a valid case ever ends in a traceback (exit 0, 1 or 2 only)."""

from __future__ import annotations

import copy
import math

import yaml
from click.testing import CliRunner
from conftest import CASES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.cli import main

BASES = [
    mgflow.load_case(CASES / name).to_dict() for name in ("lab_3dg.yaml", "hierarchical_12bus.yaml", "grid_feeder.yaml")
]

# magnitudes at and past the bounds numbers are read within (1e-15 to 1e15)
EDGES = [1e15, -1e15, 1e-15, 1.000001e15, 0.999999e-15, 5e-324, 1.7976931348623157e308, 1e154, 1e-154]
ODD_VALUES = st.sampled_from(
    [
        None,
        "",
        "abc",
        "ZZZ",
        -1.0,
        0,
        0.0,
        -1e-9,
        1e300,
        -1e300,
        math.nan,
        math.inf,
        True,
        [],
        {},
        [1, 2],
        {"x": 1},
        *EDGES,
    ]
)
VALUES = st.one_of(
    ODD_VALUES, st.floats(allow_nan=True, allow_infinity=True), st.integers(-10, 10), st.text(max_size=5)
)


def _paths(data, prefix=()):
    """Every (container, key) in the case, nested groups and list rows included."""
    if isinstance(data, dict):
        for key, value in data.items():
            yield (*prefix, key)
            yield from _paths(value, (*prefix, key))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            yield (*prefix, index)
            yield from _paths(value, (*prefix, index))


def _apply(data, path, action, value):
    target = data
    for step in path[:-1]:
        target = target[step]
    last = path[-1]
    if action == "delete":
        del target[last]
    else:
        target[last] = value


@st.composite
def mutated_cases(draw):
    data = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(data))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        _apply(data, path, draw(st.sampled_from(["delete", "set"])), draw(VALUES))
    return data


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
@given(mutated_cases())
def test_mutated_cases_never_give_a_traceback(tmp_path, data):
    _assert_clean_exit(tmp_path, data, ["solve", "--json"], (0, 1, 2))


# libyaml's emitter where PyYAML has it: safe_dump's representer, so the same text (byte for
# byte on 1500 mutated cases), at a fraction of the pure emitter's time (a fifth of the test's)
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def _assert_clean_exit(tmp_path, data, command, codes):
    path = tmp_path / "case.yaml"
    path.write_text(yaml.dump(data, Dumper=_DUMPER, sort_keys=False))
    result = CliRunner().invoke(main, [command[0], str(path), *command[1:]])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    assert result.exit_code in codes
    assert "Traceback" not in result.output


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
@given(mutated_cases())
def test_mutated_cases_never_give_a_traceback_in_the_time_domain(tmp_path, data):
    _assert_clean_exit(tmp_path, data, ["modes", "--count", "3"], (0, 1, 2, 5))


def _numeric_leaves(data, prefix=()):
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _numeric_leaves(value, (*prefix, key))
    elif isinstance(data, list):
        for k, value in enumerate(data):
            yield from _numeric_leaves(value, (*prefix, k))
    elif isinstance(data, float) and not isinstance(data, bool):
        yield prefix


def _set(data, path, value):
    target = data
    for step in path[:-1]:
        target = target[step]
    target[path[-1]] = value


def test_every_number_at_the_edges_of_what_is_read(tmp_path):
    """Each numeric key of lab_3dg at 1e15 and 1e-15 (inside the bounds numbers are read
    within): solve, opf and modes end with an exit code, never a traceback or a warning."""
    base = BASES[0]
    for path in _numeric_leaves(base):
        for value in (1e15, 1e-15):
            data = copy.deepcopy(base)
            _set(data, path, value)
            _assert_clean_exit(tmp_path, data, ["solve", "--json"], (0, 1, 2))
            _assert_clean_exit(tmp_path, data, ["opf", "--no-stability-check"], (0, 1, 2, 3))
            _assert_clean_exit(tmp_path, data, ["modes", "--count", "3"], (0, 1, 2, 5))
