from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"
SHIPPED = ["lab_3dg.yaml", "hierarchical_12bus.yaml", "droop_12bus.yaml", "grid_feeder.yaml", "case14.m"]

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session", autouse=True)
def _compiled_cache(tmp_path_factory: pytest.TempPathFactory):
    """The period maps compiled once a run, into a cache of the run's own (not the user's),
    unless MGFLOW_TEST_CACHE_DIR names one to keep across runs (libraries are named by the
    hash of their code, so a kept one is never stale)."""
    mp = pytest.MonkeyPatch()
    kept = os.environ.get("MGFLOW_TEST_CACHE_DIR")
    if kept is None and os.environ.get("PYTEST_XDIST_WORKER"):
        # one cache for the run's workers (their base temps share a parent): a map is
        # compiled once a run, not once a worker
        kept = str(tmp_path_factory.getbasetemp().parent / "compiled")
    mp.setenv("MGFLOW_CACHE_DIR", kept or str(tmp_path_factory.mktemp("compiled")))
    yield
    mp.undo()


@pytest.fixture(params=SHIPPED)
def shipped_case(request):
    import mgflow

    return mgflow.load_case(CASES / request.param)


def make_case(**tables):
    """A case from in-memory tables, with the 400 V / 10 kVA / 50 Hz base of the thesis."""
    import mgflow

    data = {"mgflow": 1, "name": "test", "base": {"s_kva": 10, "v_kv": 0.4, "f_hz": 50}}
    data.update(tables)
    return mgflow.Case.from_dict(data)


def local_cluster(n_workers: int = 2, **kwargs):
    """A Dask cluster on loopback whose every port (scheduler, dashboard, workers) the OS
    chooses: a test must not depend on what else runs on the machine."""
    import distributed

    return distributed.LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address="127.0.0.1:0",
        **kwargs,
    )


def rl_shunt_case(r_ohm: float, l_mh: float, bs_kvar: float, v_kv: float = 0.4, f_hz: float = 50.0):
    """A slack behind a series RL line feeding a bus with one shunt (100 kVA base): the
    closed forms' circuit, (R + j w L) in series with the shunt's B(w)."""
    import mgflow

    return mgflow.Case.from_dict(
        {
            "mgflow": 1,
            "name": "rl-shunt",
            "base": {"s_kva": 100, "v_kv": v_kv, "f_hz": f_hz},
            "buses": [{"id": "B0"}, {"id": "B1", "bs_kvar": bs_kvar}],
            "lines": [{"id": "L", "from": "B0", "to": "B1", "r_ohm": r_ohm, "l_mh": l_mh}],
            "sources": [{"id": "G", "bus": "B0", "kind": "slack", "v_pu": 1.0}],
        }
    )


def central_jacobian(form, state, x):
    """The power-flow residual's Jacobian at x by central differences, column by column."""
    import numpy as np

    columns = []
    for j in range(len(x)):
        h = 1e-6 * max(1.0, abs(x[j]))
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        columns.append((form.residual(form.unpack(up, state)) - form.residual(form.unpack(down, state))) / (2 * h))
    return np.column_stack(columns)


_PREPARED: dict[int, tuple[object, object]] = {}


def prepared(case):
    """The default period map of a case a module keeps (its fixtures'), prepared once: maps
    are the caller's (``mgflow.periodic.run.prepare`` builds one at each call), and these
    tests share one per case rather than build it again. Held with its case, so that an id
    is never reused for another."""
    from mgflow.periodic.run import prepare

    key = id(case)
    if key not in _PREPARED or _PREPARED[key][0] is not case:
        _PREPARED[key] = (case, prepare(case))
    return _PREPARED[key][1]
