from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

# Each process's BLAS on one thread: two xdist workers on two cores, each spinning two OpenBLAS
# threads, oversubscribe them (pss_9dg's tests: 69.7 -> 56.1 CPU-s and 164 -> 124 s with one).
# Set before numpy is first imported (no plugin imports it before this file), inherited by the
# tests' subprocesses, so that a fresh process computes the bits a worker does; a value the
# environment gives is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pytest
from hypothesis import settings

# No test depends on timing: Hypothesis's per-example deadline (200 ms by default) fails on a
# loaded machine, so it is off for every property test.
settings.register_profile("untimed", deadline=None)
settings.load_profile("untimed")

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


RUN_DIRECTORY = os.getcwd()


@pytest.fixture(autouse=True)
def _working_directory_kept():
    """Each test runs and ends where the run started: OpenDSS (dss-python, the unbalanced
    tests' second implementation) moves the process's working directory on its cd, Compile
    and Redirect and when its DataPath is set, in a test or in a module fixture set up before
    the test, and a later test of the worker that names a relative path (cases/...) failed."""
    os.chdir(RUN_DIRECTORY)
    yield
    os.chdir(RUN_DIRECTORY)


# The tests that take longest from an empty cache (seconds per test, setup and call, measured on
# 2 workers from an empty cache: the durations of the last fresh-clone run, whose slowest 25 took
# 5.5 s and more; those below it are taken as 5), by node id prefix, with the case whose map they
# compile. A session or module fixture's solve is counted on the group's first test (collection
# order), which sets it up.
LONG: tuple[tuple[str, float, str], ...] = (
    # in the VM: one solve of resonance_3dg a run (resonance_orbit) on one map, 14 CPU-s
    # serially from an empty cache (37 at -O0 when it built three maps; measured 42 s then)
    ("tests/test_pss.py::test_the_thesis_resonance_case", 16.0, "resonance_3dg"),
    ("tests/test_scan.py::test_resonance_3dg_the_switched_orbit", 1.0, "resonance_3dg"),
    # droop_3dg's orbit (droop_3dg_orbit, set up by the harmonics test) and the two solves from
    # far, in the VM: 10.5, 14.6 and 11.1 CPU-s serially (the last fresh-clone run took 15-20,
    # 18.5 and 20.8 s, before the VM's products took the one-direction tangent)
    ("tests/test_harmonics_prediction.py::test_a_droop_islands_carriers", 8.0, "droop_3dg"),
    (
        "tests/test_pss.py::test_a_droop_island_from_far_builds_its_lock_anew_and_finds_the_same_orbit[cycles:3]",
        13.0,
        "droop_3dg",
    ),
    ("tests/test_pss.py::test_a_droop_island_from_far", 8.0, "droop_3dg"),
    # droop_2dg's orbit (switched_droop_2dg, set up by the first), the renumbered one and 100
    # periods, in the VM: 4.5, 6.5 and 1.3 CPU-s serially
    ("tests/test_pss.py::test_a_switched_droop_island_finds_its_own_frequency", 5.0, "droop_2dg"),
    ("tests/test_pss.py::test_numbering_the_units_otherwise", 6.0, "droop_2dg"),
    # compiled at -O0 (in the VM, 40 CPU-s against 32: seven solves and a fresh process's on
    # droop_2dg's maps, four of them compiled): the first sets the island up, 26 CPU-s serially
    ("tests/test_periodic_model.py::test_a_map_built_at_another_lock", 13.0, "droop_2dg maps"),
    ("tests/test_periodic_model.py::", 5.0, "droop_2dg maps"),
    # pss_9dg_orbit (its -O1 compile and one solve) and pss_9dg_phi (Phi whole at it) set up by
    # test_floquet_stop's; the perturbation's 150 periods; AD's and ND's Phi from the power flow
    ("tests/test_floquet_stop.py::test_pss_9dg_multipliers_are_phis_formed_whole", 34.0, "pss_9dg"),
    ("tests/test_pss.py::test_the_thesis_9_unit_system", 5.0, "pss_9dg"),
    ("tests/test_pss.py::test_a_5_percent_perturbation", 9.0, "pss_9dg"),
    ("tests/test_pss_methods.py::test_the_methods_reach_the_newton_krylov_orbit_on_pss_9dg[bf]", 13.0, "pss_9dg"),
    ("tests/test_pss_methods.py::test_the_methods_reach_the_newton_krylov_orbit_on_pss_9dg[ad]", 6.0, "pss_9dg"),
    ("tests/test_pss_methods.py::test_the_methods_reach_the_newton_krylov_orbit_on_pss_9dg", 16.0, "pss_9dg"),
    ("tests/test_scan.py::test_the_predicted_carrier_pair_is_the_switched_orbits_on_pss_9dg", 1.0, "pss_9dg"),
    # at -O0: pss_3dg's orbit and its five methods' runs (test_pss_methods' module fixtures, the
    # carrier functions' compiles) set up by [at]; test_pss's orbit (switched_3dg) and the map's
    # compile by the tangent's, first in collection order
    ("tests/test_pss_methods.py::test_every_method_reaches_the_newton_krylov_orbit[at]", 21.0, "pss_3dg"),
    ("tests/test_pss_methods.py::test_every_method_reaches", 1.0, "pss_3dg"),
    ("tests/test_pss.py::test_the_tangent_is_the_central_difference", 6.0, "pss_3dg"),
    ("tests/test_pss_methods.py::test_the_tasks_give_the_same_numbers", 7.5, "pss_3dg"),
    ("tests/test_pss_methods.py::test_compare_methods_writes", 4.0, "pss_3dg"),
    ("tests/test_pss.py::test_the_switched_fundamentals_approach", 14.0, "pss_3dg carriers"),
    # averaged_12bus's orbit (module fixture) and brute force to 1e-9 once (brute_force_12bus)
    (
        "tests/test_pss.py::test_the_averaged_orbit_is_the_power_flow_and_its_multipliers_are_exp_lambda_t[hierarchical_12bus]",
        11.0,
        "hierarchical_12bus",
    ),
    ("tests/test_pss_methods.py::test_brute_force_reaches", 19.0, "hierarchical_12bus"),
    ("tests/test_pss_methods.py::test_brute_force_capped", 3.0, "hierarchical_12bus"),
    ("tests/test_pss_methods.py::test_end_on_a_half_wave", 7.0, "hierarchical_12bus"),
    ("tests/test_harmonics_prediction.py::test_interleaved_carriers", 8.0, "harmonics interleaved"),
    ("tests/test_pss.py::test_interleaved_carriers", 5.0, "harmonics interleaved"),
    ("tests/test_matpower_library.py::test_library_case_solves_matpowers_equations[case_SyntheticUSA.m]", 9.0, ""),
    ("tests/test_matpower_library.py::test_library_case_solves_matpowers_equations[case_ACTIVSg70k.m]", 6.0, ""),
    ("tests/test_pss_no_carrier.py::test_pss_without_a_converter", 8.0, "no carrier"),
    ("tests/test_loop_flux.py::test_a_mode_at_the_margin", 5.0, "loop flux"),
    ("tests/test_fuzz_cases.py::test_every_number_at_the_edges", 12.0, ""),
    ("tests/test_fuzz_cases.py::test_mutated_cases_never_give_a_traceback_in_the_time_domain", 0.0, ""),
    ("tests/test_fuzz_cases.py::test_mutated_cases_never_give_a_traceback", 8.0, ""),
    ("tests/test_docs.py::test_every_documented_mgflow_command_runs_with_its_exit_code[docs/pss.md:183]", 10.0, ""),
    (
        "tests/test_scan_closed_loop.py::test_the_closed_loop_impedance_is_the_time_domains_response_to_an_injected_current[hierarchical_12bus-B3-1100.0]",
        8.0,
        "",
    ),
    ("tests/test_studies.py::test_a_port_that_is_not_dask_fails_within_the_bound", 7.0, ""),
    ("tests/test_pss.py::test_an_orbit_that_overflows", 5.0, ""),
    (
        "tests/test_pss.py::test_the_averaged_orbit_is_the_power_flow_and_its_multipliers_are_exp_lambda_t[droop_12bus]",
        7.5,
        "",
    ),
    ("tests/test_pss.py::test_the_averaged_orbit_is_the_power_flow", 5.0, ""),
)
# The level the tests compile their period maps at (MGFLOW_COMPILE_OPT, read by
# mgflow.periodic.compiled): -O0 compiles in about a third of -O1's CPU time and evaluates
# about 3.5x slower, the values the same to the bit (tests/test_compile_opt.py). A test's run is
# a few Newton steps and a Floquet block, where the compile dominates; pss_9dg's tests run its
# map for hundreds of periods and many Phi columns (the perturbation's 150 periods, AD's and
# ND's Phi, brute force), where -O1's evaluation pays. Every test of one map takes one level, so
# that the map compiles once.
SHORT_RUNS_OPT = "-O0"
# The 12-bus's tests run brute force's hundreds of periods, at -O1 too (test_pss_methods'
# averaged_12bus: its two tests took 25 s each at -O1 and 67 s at -O0 from an empty cache on 2
# workers), with test_pss's orbit of the same map, which would otherwise compile it a second
# time at -O0. pss_3dg's, which form Phi by five methods and central differences, are at -O0:
# its five functions (the period, the block tangent and the three carrier functions) compile
# in 10 CPU-s against 37 at -O1 (the DEE carrier's alone 3.3 against 15.6), and its tests'
# evaluation takes 20 CPU-s more (62 CPU-s in all against 71, test_pss's command-line runs
# included, which compiled it again at -O0).
# A map built for a solve or two whose -O0 compile is large beside its evaluation is evaluated
# by CasADi's VM instead ("vm": no compiler, 2-3.5x -O0's evaluation time, the values the same
# to the bit, tests/test_compile_vm.py; Newton's products there take the one-direction
# tangent, a quarter of the block's time). droop_3dg's and droop_2dg's tests build maps anew
# at other locks, each a compile of its own. resonance_3dg's one solve a run
# (resonance_orbit), on its power flow's map alone, takes 14.6 CPU-s in the VM against 17.1
# at -O0 (8.2 of them the compile); it took 37.4 at -O0 and 42.2 in the VM when Newton's
# first steps built two maps more. The maps that stay compiled are those evaluated long: lab_3dg's
# averaged map (22320 steps) and the carriers' sweep to m_f 400 compile in 2-7 CPU-s at -O0
# and evaluate 2.2x slower in the VM; their -O1 compile is 5x -O0's, more than it saves.
OPT_BY_MAP = {
    **dict.fromkeys(("pss_9dg", "hierarchical_12bus"), "-O1"),
    **dict.fromkeys(("droop_3dg", "droop_2dg", "resonance_3dg"), "vm"),
}
_MAP_OF: dict[str, str] = {}  # node id -> the map of its dealing group, filled at collection


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MGFLOW_COMPILE_OPT", OPT_BY_MAP.get(_MAP_OF.get(item.nodeid, ""), SHORT_RUNS_OPT))
        yield


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    groups = _groups(items)
    _MAP_OF.update({item.nodeid: key for key, group in groups.items() for item in group})
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    if workers > 1:
        items[:] = _dealt(groups, len(items), workers)


def _dealt(groups: dict[str, list[pytest.Item]], count: int, workers: int) -> list[pytest.Item]:
    """The groups as ``workers`` shares in a row, of equal counts: work stealing hands each
    worker a contiguous share of the collection and steals from the ends of the queues. The
    long groups are spread over the shares longest first (to the least loaded), so each worker
    starts on a long test and the short ones are left at the ends for stealing."""
    cost = {key: sum(_cost_s(item.nodeid) for item in group) for key, group in groups.items()}
    shares: list[list[pytest.Item]] = [[] for _ in range(workers)]
    loads = [0.0] * workers
    size = count // workers
    for key in sorted(groups, key=lambda k: -cost[k]):
        room = [k for k in range(workers) if len(shares[k]) + len(groups[key]) <= size] or list(range(workers))
        k = min(room, key=lambda k: (loads[k], len(shares[k])))
        shares[k].extend(groups[key])
        loads[k] += cost[key]
    return [item for share in shares for item in share]


def _cost_s(nodeid: str) -> float:
    return next((s for prefix, s, _ in LONG if nodeid.startswith(prefix)), 0.0)


def _groups(items: list[pytest.Item]) -> dict[str, list[pytest.Item]]:
    """The items that must run on one worker, in collection order within each group: those of
    one module sharing a module-scoped fixture (apart, each worker would set it up) and those
    compiling one map of LONG (apart, one worker would wait for the other's compile). A group
    is keyed by its map, else by its first item."""
    parent: dict[str, str] = {}

    def root(key: str) -> str:
        while parent.setdefault(key, key) != key:
            key = parent[key]
        return key

    def join(a: str, b: str) -> None:
        a, b = root(a), root(b)
        if a != b:  # a map's name stays the root, so it keys the group
            parent[b if a.startswith("map:") else a] = a if a.startswith("map:") else b

    for item in items:
        info = getattr(item, "_fixtureinfo", None)  # a test function's fixtures (none for other items)
        for name, defs in info.name2fixturedefs.items() if info is not None else ():
            if defs and defs[-1].scope == "module":
                join(f"{item.nodeid.split('::')[0]}::{name}", item.nodeid)
        label = next((m for prefix, _, m in LONG if item.nodeid.startswith(prefix)), "")
        if label:
            join(f"map:{label}", item.nodeid)
    groups: dict[str, list[pytest.Item]] = {}
    for item in items:
        key = root(item.nodeid)
        groups.setdefault(key.removeprefix("map:") if key.startswith("map:") else key, []).append(item)
    return groups


def droop_3dg_data() -> dict[str, Any]:
    """pss_3dg under droop control alone (its frequency an unknown), at m_f = 100."""
    import yaml

    data = yaml.safe_load((CASES / "pss_3dg.yaml").read_text())
    del data["secondary"]
    for dg in data["dgs"]:
        dg["control"] = "droop"
        dg["converter"]["m_f"] = 100
    return data


def droop_2dg_data() -> dict[str, Any]:
    """droop_3dg without DG2, its loads scaled to the two units' 20 kVA: the smallest such
    island whose carriers' lock matters (m_f times DG3's angle from DG1's is 0.11 rad),
    stable (max |mu| 0.977); its prepare and solve take 6 CPU-s in the VM against 15."""
    data = droop_3dg_data()
    data["dgs"] = [dg for dg in data["dgs"] if dg["id"] != "DG2"]
    share = len(data["dgs"]) / 3
    for load in data["loads"]:
        for key in ("p_kw", "q_kvar"):
            if key in load:
                load[key] *= share
        for key in ("r_ohm", "l_mh"):
            if key in load:
                load[key] /= share
    return data


@pytest.fixture(scope="session")
def droop_3dg_orbit():
    """The droop_3dg island's orbit from its power flow (10 multipliers), solved once a run
    for test_pss's from-far tests (their reference, whose map, ``prepared``, they start on)
    and test_harmonics_prediction's droop island (the orbit its prediction is checked
    against): 10.5 CPU-s in the VM. Dealt to one worker by LONG's map label."""
    import mgflow
    from mgflow.periodic.run import pss

    case = mgflow.Case.from_dict(droop_3dg_data())
    return case, pss(prepared(case))


@pytest.fixture(scope="session")
def pss_9dg_orbit():
    """pss_9dg (the thesis's chapter-4 system) from its power flow to 1e-10, its 10 largest
    multipliers, on its default map (``prepared``): one solve a run for test_pss's,
    test_scan's, test_floquet_stop's and test_pss_methods' tests (9 CPU-s at -O1; each solved
    it, 4.8 CPU-s with one multiplier, 9 with ten; test_pss_methods' own to 1e-11 is 8.8e-11
    from it). Dealt to one worker by LONG's map label."""
    import mgflow
    from mgflow.periodic.run import pss

    case = mgflow.load_case(CASES / "pss_9dg.yaml")
    return case, pss(prepared(case))


@pytest.fixture(scope="session")
def pss_9dg_phi(pss_9dg_orbit):
    """Phi formed whole at pss_9dg's orbit: the block tangent's images of the reduction's
    basis, on every state (209 products, 4.2 CPU-s at -O1), once a run for the tests that
    read it (test_floquet_stop's dense multipliers, test_pss's perturbation)."""
    case, result = pss_9dg_orbit
    problem = prepared(case).problem
    return problem.block_tangent(result.x0, problem.reduction.basis.toarray())


@pytest.fixture(scope="session")
def resonance_orbit():
    """The thesis's Case I (resonance_3dg) switched orbit from its power flow, with its largest
    Floquet multiplier: one solve a run for the tests that read it (test_pss's exit 5 and
    test_scan's harmonics). They are dealt to one worker by LONG's map label.

    Solved on the map of the power flow's lock alone: the orbit being unstable, Newton's
    first steps (mismatch 9.4 p.u.) take DG2's carrier past what that map follows, and pss
    builds the map anew there, twice (three compiles, 27 of the solve's 37 CPU-s at -O0),
    though the orbit lies 4e-5 carrier periods from the power flow's lock (the map follows
    0.01). With the iterates kept on the first map the same Newton steps reach the orbit
    (the same mismatches to 1e-9), and the map follows its carriers there: it is the
    switched system's orbit, not an artefact of a map held past its lock."""
    import dataclasses

    import mgflow
    from mgflow.periodic.run import prepare, pss

    case = mgflow.load_case(CASES / "resonance_3dg.yaml")
    prep = prepare(case)
    held = dataclasses.replace(prep, problem=dataclasses.replace(prep.problem, within=lambda x: True))
    orbit = pss(held, floquet_count=1)
    assert prep.problem.within(orbit.x0)  # the orbit is where the map follows the carriers
    return case, orbit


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
    chooses: a test must not depend on what else runs on the machine. Its nannies write
    their workers' environment (distributed.nanny.pre-spawn-environ: OMP_NUM_THREADS=1,
    OPENBLAS_NUM_THREADS=1, ...) into this process's os.environ and leave it there; it is
    put back once the cluster is up, so that a later test's subprocess starts as this
    process did (test_periodic_model's fresh process, its BLAS then on one thread, found
    other bits than the worker's two)."""
    import distributed

    kept = dict(os.environ)
    try:
        return distributed.LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            host="127.0.0.1",
            scheduler_port=0,
            dashboard_address="127.0.0.1:0",
            **kwargs,
        )
    finally:
        os.environ.clear()
        os.environ.update(kept)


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
