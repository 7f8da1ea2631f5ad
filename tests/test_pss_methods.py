"""The transition-matrix methods of ``mgflow pss --method`` (thesis ch. 2.1) against truths
they do not compute: the Newton-Krylov orbit, a central-difference Phi written here, the
closed form of brute force's rate, the executors against each other."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import CASES, local_cluster, prepared

import mgflow
from mgflow import defaults
from mgflow.cli import main
from mgflow.errors import CaseError, ConvergenceError
from mgflow.periodic import compare
from mgflow.periodic.methods import METHODS, ad, at, dee, end, nd
from mgflow.periodic.methods.bf import cycles_to
from mgflow.periodic.run import machinery, pss
from mgflow.periodic.tasks import InProcess, chunked

PHI_METHODS = ("at", "nd", "ad", "dee")


@pytest.fixture(scope="module")
def pss_3dg():
    case = mgflow.load_case(CASES / "pss_3dg.yaml")
    return case, pss(prepared(case), tol=1e-12)


@pytest.fixture(scope="module")
def runs_3dg(pss_3dg):
    case, _ = pss_3dg
    return {name: pss(prepared(case), method=name, tol=1e-10) for name in (*PHI_METHODS, "fd")}


def _machinery(case, method="at"):
    prep = prepared(case)
    return prep, machinery(prep, METHODS[method], InProcess(2), 100)[0]


def _relative(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("method", [*PHI_METHODS, "fd"])
def test_every_method_reaches_the_newton_krylov_orbit(pss_3dg, runs_3dg, method):
    _, reference = pss_3dg
    result = runs_3dg[method]
    assert result.method == method and result.mismatch_history[-1] <= 1e-10
    assert np.max(np.abs(result.x0 - reference.x0)) < 1e-8
    assert result.period_s == pytest.approx(reference.period_s, rel=1e-12)


@pytest.mark.parametrize("method", ["at", "ad"])
def test_the_exact_jacobians_converge_quadratically_with_all_multipliers(pss_3dg, runs_3dg, method):
    _, reference = pss_3dg
    result = runs_3dg[method]
    history = result.mismatch_history
    for before, after in itertools.pairwise(history):
        assert after <= max(20.0 * before**2, 1e-12)
    assert len(result.multipliers) == len(prepared(pss_3dg[0]).problem.reduction.kept)  # every one
    for mu in reference.multipliers[:4]:  # the leading ones nk found, by another algorithm
        assert np.min(np.abs(result.multipliers - mu)) < 1e-6


@pytest.mark.parametrize("method", ["ad", "nd", "bf"])
def test_the_methods_reach_the_newton_krylov_orbit_on_pss_9dg(pss_9dg_orbit, method):
    """The thesis's chapter-4 system from its power flow to 1e-8 (AT's Phi is AD's to 1e-11 and
    FD's blocks AT's, above; their pss_9dg runs are in benchmarks/pss_methods.py). The
    reference is conftest's pss_9dg_orbit, the run's one Newton-Krylov solve of it (to 1e-10:
    4.1e-11, which one more step to 5.7e-14 moves by 8.8e-11 and its max |mu| by 1e-11)."""
    case, reference = pss_9dg_orbit
    result = pss(prepared(case), method=method, tol=1e-8)
    # a mismatch of 1e-8 is within 1e-8 / (1 - max |mu|) of the orbit (brute force's is only that)
    bound = 1e-8 if method != "bf" else 2e-8 / (1.0 - reference.max_abs_multiplier)
    assert np.max(np.abs(result.x0 - reference.x0)) < bound
    if method != "bf":
        assert result.max_abs_multiplier == pytest.approx(reference.max_abs_multiplier, abs=1e-6)


def test_at_phi_is_a_central_difference_phi_and_ad_and_nd_agree_within_their_errors(pss_3dg):
    case, reference = pss_3dg
    prep, m = _machinery(case)
    x, red = reference.x0, prep.problem.reduction
    basis = red.basis.toarray()
    h = 1e-6  # truncation h^2 |P'''| ~ 1e-12, round-off 1e-16 / h ~ 1e-10
    central = np.column_stack(
        [
            (prep.problem.period(x + h * basis[:, k]) - prep.problem.period(x - h * basis[:, k]))[red.kept] / (2 * h)
            for k in range(basis.shape[1])
        ]
    )
    phi_at = at.transition(m, x)
    assert _relative(phi_at, central) < 1e-6
    # AD: the same discrete Jacobian by another route (directions through the period)
    assert _relative(ad.transition(m, x), phi_at) < 1e-11
    # ND: forward differences, documented good to about 1e-7-1e-6 relative (measured 1.3e-7)
    assert _relative(nd.transition(m, x), phi_at) < 1e-6


def test_dee_approximates_the_monodromy_and_its_largest_multiplier_is_at_s(pss_3dg, runs_3dg):
    case, reference = pss_3dg
    _, m = _machinery(case, "dee")
    phi_at, phi_dee = at.transition(m, reference.x0), dee.transition(m, reference.x0)
    error = _relative(phi_dee, phi_at)
    assert 1e-7 < error < 1e-4  # an approximation of its own (measured 3.7e-6), not AT's matrix
    assert abs(runs_3dg["dee"].max_abs_multiplier - runs_3dg["at"].max_abs_multiplier) < 1e-3


def test_fd_steps_are_the_shooting_orbit_at_every_carrier(pss_3dg, runs_3dg):
    case, reference = pss_3dg
    _, m = _machinery(case, "fd")
    ours, theirs = m.carrier_starts(runs_3dg["fd"].x0), m.carrier_starts(reference.x0)
    assert len(ours) == prepared(case).bridges.m_f
    assert max(np.max(np.abs(a - b)) for a, b in zip(ours, theirs, strict=True)) < 1e-8
    assert runs_3dg["fd"].stable is None and runs_3dg["fd"].status == "not assessed"


def test_end_refuses_a_switched_case_and_says_why(pss_3dg):
    with pytest.raises(CaseError, match=r"half-wave symmetry.*regular sampling"):
        pss(prepared(pss_3dg[0]), method="end")


@pytest.fixture(scope="module")
def averaged_12bus():
    case = mgflow.load_case(CASES / "hierarchical_12bus.yaml")
    return case, pss(prepared(case), tol=1e-11, init="cycles:2")


def test_end_on_a_half_wave_symmetric_case_finds_the_orbit_in_half_periods(averaged_12bus):
    case, reference = averaged_12bus
    result = pss(prepared(case), method="end", tol=1e-10, init="cycles:2")
    assert np.max(np.abs(result.x0 - reference.x0)) < 1e-8
    assert result.cycles < len(result.mismatch_history) * (len(reference.x0) + 1) / 2 + 1
    # the full Phi from the half period's, (S Phi_half)^2, is the map's (AD's): Phi_half by
    # central differences here (END's own forward ones carry ND's error, times |Phi_half|)
    prep, m = _machinery(case, "end")
    x, red = reference.x0, prep.problem.reduction
    basis, h = red.basis.toarray(), 1e-5

    def half(z):
        return m.run("half_period", [(z, m.p)])[0][0].ravel()

    phi_half = np.column_stack(
        [(half(x + h * basis[:, k]) - half(x - h * basis[:, k]))[red.kept] / (2 * h) for k in range(basis.shape[1])]
    )
    s_kept = end._reduced(m, m.symmetry)
    assert _relative((s_kept @ phi_half) @ (s_kept @ phi_half), ad.transition(m, x)) < 1e-6


def test_end_checks_that_its_half_period_orbit_closes(averaged_12bus):
    """A symmetry the map does not have (every state taken as kept) is caught by the check
    over the full period, not returned as an orbit."""
    case, reference = averaged_12bus
    _, m = _machinery(case, "end")
    wrong = dataclasses.replace(m, symmetry=np.ones(len(reference.x0)))
    try:
        report = end.solve(wrong, reference.x0, 1e-10, 10)
    except ConvergenceError as caught:
        assert "does not close over the full period" in str(caught)
    else:
        assert not report.converged


@pytest.fixture(scope="module")
def brute_force_12bus(averaged_12bus):
    """Brute force on the 12-bus to 1e-9 from cycles:2, uncapped (max_cycles only stops its
    periods, so a capped run's are the first of these)."""
    case, _ = averaged_12bus
    return pss(prepared(case), method="bf", tol=1e-9, init="cycles:2")


def test_brute_force_reaches_the_orbit_at_the_rate_max_mu_predicts(averaged_12bus, brute_force_12bus):
    _, reference = averaged_12bus
    result = brute_force_12bus
    # a mismatch of tol leaves brute force tol / (1 - max |mu|) from the orbit
    assert np.max(np.abs(result.x0 - reference.x0)) < 2e-9 / (1.0 - reference.max_abs_multiplier)
    history = np.array(result.mismatch_history)
    tail = history[len(history) // 2 :]
    rate = (tail[-1] / tail[0]) ** (1.0 / (len(tail) - 1))
    assert rate == pytest.approx(reference.max_abs_multiplier, abs=2e-3)


def test_brute_force_capped_says_how_many_more_cycles_and_they_suffice(averaged_12bus, brute_force_12bus):
    """The cycles the capped run projects suffice: the uncapped run (the same periods, not
    stopped) reaches tol within them, as a run capped there would."""
    case, _ = averaged_12bus
    with pytest.raises(ConvergenceError, match="more cycles to 1e-09") as caught:
        pss(prepared(case), method="bf", tol=1e-9, init="cycles:2", max_cycles=150)
    history = caught.value.mismatch_history
    assert tuple(history) == brute_force_12bus.mismatch_history[: len(history)]  # the same periods
    more = cycles_to(1e-9, history)
    assert more is not None
    needed = len(brute_force_12bus.mismatch_history)
    cap = len(history) + math.ceil(1.2 * more)
    assert needed <= cap + 1  # they suffice: a run capped at cap evaluates cap + 1 periods
    assert needed >= len(history) + 0.8 * more  # the projection was not far short


def test_the_tasks_give_the_same_numbers_on_every_executor(pss_3dg, runs_3dg):
    case, _ = pss_3dg
    serial = runs_3dg["nd"]  # pss(prepared(case), method="nd", tol=1e-10), in this process
    local = pss(prepared(case), method="nd", tol=1e-10, workers=2)
    assert np.max(np.abs(local.x0 - serial.x0)) <= 1e-12
    assert np.max(np.abs(local.multipliers - serial.multipliers)) <= 1e-12
    pytest.importorskip("dask.distributed")
    with local_cluster() as c:
        remote = pss(prepared(case), method="nd", tol=1e-10, scheduler=c.scheduler_address)
        at_remote = pss(prepared(case), method="at", tol=1e-10, scheduler=c.scheduler_address)
    assert np.max(np.abs(remote.x0 - serial.x0)) <= 1e-12
    assert np.max(np.abs(remote.multipliers - serial.multipliers)) <= 1e-12
    at_here = runs_3dg["at"]  # pss(prepared(case), method="at", tol=1e-10)
    assert np.max(np.abs(at_remote.multipliers - at_here.multipliers)) <= 1e-12


def test_chunks_cover_the_calls_in_order_and_balance():
    calls = [(k,) for k in range(23)]
    for parts in (1, 2, 4, 8, 40):
        chunks = chunked(calls, parts)
        assert [c for chunk in chunks for c in chunk] == calls
        assert max(map(len, chunks)) - min(map(len, chunks)) <= 1


def _served_from(runs, case, monkeypatch):
    """compare_methods' solves of ``case`` by the methods in ``runs`` answered with those runs
    (pss on the same case with the default start, tolerance and iterations, in this process),
    the other methods solved; returns the methods served, in order."""
    solved, served = compare.pss, []
    defaults_asked = ("pf", defaults.PSS_TOL_PU, defaults.PSS_MAX_ITER, None, None)

    def pss_once(prep, init, tol, max_iter, method, **options):
        asked = (init, tol, max_iter, options["workers"], options["scheduler"])
        if method in runs and asked == defaults_asked and prep.case.to_dict() == case.to_dict():
            served.append(method)
            return runs[method]
        return solved(prep, init, tol, max_iter, method=method, **options)

    monkeypatch.setattr(compare, "pss", pss_once)
    return served


def test_compare_methods_writes_the_tables_and_a_failure_is_a_row(tmp_path, pss_3dg, runs_3dg, monkeypatch):
    """The command's comparison of pss_3dg, its runs of at, nd, ad, dee and fd those of this
    module (runs_3dg: pss with the start, tolerance and iterations the command gives them, on
    the same case), handed to it rather than solved a second time; newton-krylov, end's
    refusal and brute force's 40 cycles are run."""
    served = _served_from(runs_3dg, pss_3dg[0], monkeypatch)
    out = tmp_path / "out"
    result = CliRunner().invoke(
        main,
        [
            "pss",
            str(CASES / "pss_3dg.yaml"),
            "--compare-methods",
            "--max-cycles",
            "40",
            "--out",
            str(out),
            "--plot",
            str(out),
        ],
    )
    assert result.exit_code == 1, result.output  # end refuses, brute force runs away from an unstable orbit
    assert "regular sampling" in result.output and "no steady decrease" in result.output
    assert sorted(served) == sorted(runs_3dg)
    data = json.loads((out / "methods.json").read_text())
    assert set(data["methods"]) == set(METHODS)
    for name, run in runs_3dg.items():
        assert data["methods"][name]["max_abs_mu"] == run.max_abs_multiplier
    for name in ("newton-krylov", *PHI_METHODS, "fd"):
        assert data["methods"][name]["converged"]
    mu = [data["methods"][name]["max_abs_mu"] for name in ("newton-krylov", "at", "nd", "ad")]
    assert max(mu) - min(mu) < 1e-6
    lines = (out / "methods.csv").read_text().splitlines()
    assert lines[0] == "method,iteration,mismatch_pu,time_s" and len(lines) > 20
    assert (out / "methods.png").stat().st_size > 10_000


def test_an_unknown_method_is_bad_input():
    result = CliRunner().invoke(main, ["pss", str(CASES / "pss_3dg.yaml"), "--method", "shooting"])
    assert result.exit_code == 2 and "newton-krylov, at, nd" in result.output


def test_a_comparison_is_handed_over_after_each_method(pss_3dg, runs_3dg, monkeypatch):
    """nd's run is this module's (runs_3dg, ``_served_from``), newton-krylov's solved."""
    served = _served_from(runs_3dg, pss_3dg[0], monkeypatch)
    seen = []
    final = compare.compare_methods(pss_3dg[0], tol=1e-10, methods=("newton-krylov", "nd"), on_run=seen.append)
    assert served == ["nd"]
    assert [c.pending for c in seen] == [("nd",), ()]
    assert seen[0].status == "running" and seen[0].to_dict()["pending"] == ["nd"]
    assert final.status == "completed" and final.gap_to_newton_krylov(final.runs[1]) < 1e-8
