"""A case's period map is an object its caller owns (``prepare``), not a state of the process:
no earlier call, whatever map it built (another lock of a droop island's carriers, a map
rebuilt inside a solve), changes what a later ``pss(case)`` finds. The truth is a fresh
process: bit for bit its orbit and multipliers."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import droop_2dg_data

import mgflow
from mgflow.periodic.run import prepare, pss

LOCK_SHIFT_RAD = 2e-4  # a tenth of what the map follows (MARGIN: 0.01 carrier, 6e-4 rad at m_f 100)

FRESH = """
import json, sys
import mgflow
result = mgflow.pss(mgflow.load_case(sys.argv[1]))
print(json.dumps({"x0": result.x0.tobytes().hex(), "mu": result.multipliers.tobytes().hex()}))
"""


def _bits(result: Any) -> dict[str, str]:
    return {"x0": result.x0.tobytes().hex(), "mu": result.multipliers.tobytes().hex()}


@pytest.fixture(scope="module")
def island(tmp_path_factory: pytest.TempPathFactory) -> tuple[mgflow.Case, dict[str, str]]:
    """The case, and its orbit and multipliers from a process that ran nothing else."""
    path = Path(tmp_path_factory.mktemp("island")) / "island.yaml"
    path.write_text(yaml.safe_dump(droop_2dg_data()), encoding="utf-8")
    out = subprocess.run([sys.executable, "-c", FRESH, str(path)], capture_output=True, text=True, check=True)
    return mgflow.load_case(path), json.loads(out.stdout.splitlines()[-1])


def _near_lock(case: mgflow.Case) -> np.ndarray:
    """The power-flow state with every unit's angle turned by LOCK_SHIFT_RAD: a lock the
    default map's problem still takes as its own, read on another map."""
    prep = prepare(case)
    x = prep.x_pf[: prep.model.n_x].copy()
    x[prep.problem.angle_states] += LOCK_SHIFT_RAD
    assert prep.problem.within(np.concatenate([x, prep.x_pf[prep.model.n_x :]]))
    assert prepare(case, lock_at=x).sampling != prep.sampling  # another map
    return x


def test_a_map_built_at_another_lock_leaves_the_next_pss_of_the_case_as_a_fresh_process_finds(island) -> None:
    """Earlier, prepare(case, lock_at=x) replaced the map that the next pss(case) took from a
    cache keyed by id(case): that pss then solved on the other lock's map."""
    case, fresh = island
    x = _near_lock(case)
    assert _bits(pss(case)) == fresh
    prepare(case, lock_at=x)
    pss(case, init="flat")  # rebuilds its map where the flat start puts the carriers
    assert _bits(pss(case)) == fresh


def test_a_prepared_map_is_the_callers_and_a_solve_on_it_leaves_it_as_it_was(island) -> None:
    """pss on a Prepared rebuilds where it must (from flat) into maps of its own: the one
    given keeps its lock, and solving on it again finds the fresh process's orbit."""
    case, fresh = island
    prep = prepare(case)
    sampling, libraries = prep.sampling, dict(prep.libraries)
    pss(prep, init="flat")
    assert prep.sampling == sampling and prep.libraries == libraries
    assert _bits(pss(prep)) == fresh
    elsewhere = prepare(case, lock_at=_near_lock(case))
    assert _bits(pss(elsewhere)) != fresh  # the lock is what the first test's cache carried over
