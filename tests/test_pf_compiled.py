"""The power flow keeps a case's compiled equations with the case (``Case.derived``):
solving it again must give, to the bit, what equations compiled afresh give, whatever the
kept ones were used for before (other starts, other frequencies) and however many threads
solve the case at once."""

from __future__ import annotations

import json
import threading
from typing import Any

import pytest
from conftest import CASES, SHIPPED

import mgflow
from mgflow.network import compile_network
from mgflow.pf.formulation import Formulation
from mgflow.pf.start import INITS


def _figures(result: Any) -> str:
    """Every figure of the result but its timings, as text that compares floats to the bit
    (repr round-trips) and nan equal to nan."""
    figures: dict[str, Any] = result.to_dict()
    figures.pop("timings_s")
    return json.dumps(figures, sort_keys=True)


def _fresh(case: mgflow.Case, init: str) -> str:
    return _figures(mgflow.solve(case, init=init, formulation=Formulation(compile_network(case))))


@pytest.mark.parametrize("name", SHIPPED)
def test_kept_equations_give_the_figures_of_fresh_ones(name: str) -> None:
    case = mgflow.load_case(CASES / name)
    # Every start first: a droop case iterates through other frequencies on each, so the
    # kept Y(nu) has been refilled at several before the solves compared.
    for init in INITS:
        mgflow.solve(case, init=init)
    for init in INITS:
        assert _figures(mgflow.solve(case, init=init)) == _fresh(case, init)


def test_kept_equations_are_compiled_once_per_case() -> None:
    case = mgflow.load_case(CASES / "droop_12bus.yaml")
    mgflow.solve(case)
    kept = case.derived("power_flow", lambda _: pytest.fail("compiled again"))
    mgflow.solve(case, init="dc")
    assert case.derived("power_flow", lambda _: pytest.fail("compiled again")) is kept


def test_a_solve_while_the_kept_equations_are_in_use_takes_its_own(monkeypatch: pytest.MonkeyPatch) -> None:
    case = mgflow.load_case(CASES / "droop_12bus.yaml")
    mgflow.solve(case)
    kept = case.derived("power_flow", lambda _: pytest.fail("compiled again"))
    monkeypatch.setattr(kept.form, "residual", lambda state: pytest.fail("iterated on the kept equations"))
    with kept.in_use:  # as if another thread were iterating on them now
        busy = _figures(mgflow.solve(case, init="flat"))
    assert busy == _fresh(case, "flat")


def test_threads_solving_one_case_get_the_sequential_figures() -> None:
    case = mgflow.load_case(CASES / "droop_12bus.yaml")
    expected = {init: _fresh(case, init) for init in INITS}
    got: list[tuple[str, str]] = []
    lock = threading.Lock()

    def work(init: str) -> None:
        for _ in range(5):
            figures = _figures(mgflow.solve(case, init=init))
            with lock:
                got.append((init, figures))

    threads = [threading.Thread(target=work, args=(init,)) for init in INITS * 2]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(got) == 5 * len(threads)
    assert all(figures == expected[init] for init, figures in got)
