"""What is made from a case: the values a case keeps (``Case.derived``) hold no cycle back
to it, and the cases made from a case carry every field of it besides the data they change."""

from __future__ import annotations

import dataclasses
import gc
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest
from conftest import CASES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mgflow.pf.solve as pf_solve
from mgflow import load_case
from mgflow.case.model import Case
from mgflow.case.steps import Step, apply_step
from mgflow.cases import synthetic
from mgflow.pf.islands import split_islands
from mgflow.studies.sweep import droop_only


@contextmanager
def _no_cyclic_gc() -> Iterator[None]:
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


@pytest.fixture
def compiles(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The name of each case whose power-flow network is compiled, as it happens."""
    seen: list[str] = []
    compile_network = pf_solve.compile_network

    def counted(case: Case) -> Any:
        seen.append(case.name)
        return compile_network(case)

    monkeypatch.setattr(pf_solve, "compile_network", counted)
    return seen


def test_a_solved_case_is_freed_by_its_reference_count_alone(compiles: list[str]) -> None:
    with _no_cyclic_gc():
        case = synthetic(300, 4, feeder_x_pu=0.05)
        for _ in range(3):
            pf_solve.solve(case)
        assert compiles == [case.name]  # the equations compiled at the first solve are reused
        alive = weakref.ref(case)
        del case
        assert alive() is None


def _holding(case: Case) -> dict[str, Any]:
    return {"case": case, "size": len(case.buses)}


def _nested(case: Case) -> dict[str, Any]:
    return {"inner": case.derived("holding", _holding), "case": case}


@pytest.mark.parametrize("compute", [_holding, _nested], ids=["holds its case", "derives inside"])
def test_any_value_that_holds_its_case_leaves_no_cycle(compute: Callable[[Case], dict[str, Any]]) -> None:
    with _no_cyclic_gc():
        case = load_case(CASES / "lab_3dg.yaml")
        value = case.derived("value", compute)
        assert case.derived("value", compute) is value
        assert value["case"] == case and value["case"].notes == case.notes
        alive = weakref.ref(case)
        del case
        assert alive() is None


def test_the_value_s_own_case_takes_the_case_s_values_and_keeps_its_own_after(compiles: list[str]) -> None:
    """A network compiled from a case keeps a twin of the case: solving the twin reuses the
    case's equations while the case lives, and its own once the case is gone."""
    with _no_cyclic_gc():
        case = load_case(CASES / "lab_3dg.yaml")
        first = pf_solve.solve(case)
        twin = case.derived("power_flow", pf_solve._compile).form.net.case
        assert twin == case and twin is not case
        again = pf_solve.solve(twin)
        assert again.mismatch_history == first.mismatch_history and again.frequency_hz == first.frequency_hz
        assert len(compiles) == 1
        del case
        pf_solve.solve(twin)
        pf_solve.solve(twin)
        assert len(compiles) == 2


# ---- every field of a case made from a case ---------------------------------------------
# Each field of Case but its data, with values to give it: a new field needs its strategy here.
_OTHER_FIELDS = {
    "source": st.text(min_size=1, max_size=20),
    "notes": st.lists(st.text(max_size=30), max_size=3).map(tuple),
}
_FIELDS = st.fixed_dictionaries({f.name: _OTHER_FIELDS[f.name] for f in dataclasses.fields(Case) if f.name != "data"})


def _two_islands() -> Case:
    data = load_case(CASES / "lab_3dg.yaml").to_dict()
    data["lines"] = [line for line in data["lines"] if line["id"] != "L23"]
    return Case.from_dict(data)


_LAB = load_case(CASES / "lab_3dg.yaml")
_H12 = load_case(CASES / "hierarchical_12bus.yaml")
_SPLIT = _two_islands()

# (the case, what makes cases from it, what the made case's data must say)
_MAKERS: dict[str, tuple[Case, Callable[[Case], list[Case]], Callable[[Case], bool]]] = {
    "with_base": (_LAB, lambda c: [c.with_base(f_hz=60.0)], lambda m: m.base["f_hz"] == 60.0),
    "with_values mapping": (_LAB, lambda c: [c.with_values({"V2.p_kw": 2.0})], lambda m: m.loads[1]["p_kw"] == 2.0),
    "with_values triples": (_LAB, lambda c: [c.with_values([("DG1", "kp", 2e-5)])], lambda m: m.dgs[0]["kp"] == 2e-5),
    "edited": (_LAB, lambda c: [c.edited(c.to_dict())], lambda m: m.data == _LAB.data),
    "apply_step": (
        _LAB,
        lambda c: [apply_step(c, Step("s", (("V2", "q_kvar", 0.5),)))],
        lambda m: m.loads[1]["q_kvar"] == 0.5,
    ),
    "droop_only": (_H12, lambda c: [droop_only(c)], lambda m: all(dg["control"] == "droop" for dg in m.dgs)),
    "split_islands": (_SPLIT, split_islands, lambda m: len(m.islands) == 1),
}


@pytest.mark.parametrize("maker", list(_MAKERS))
@settings(max_examples=15, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fields=_FIELDS)
def test_a_case_made_from_a_case_carries_every_other_field(maker: str, fields: dict[str, Any]) -> None:
    base, make, changed = _MAKERS[maker]
    case = dataclasses.replace(base, **fields)
    made = make(case)
    assert made and all(changed(m) for m in made)
    for m in made:
        assert {name: getattr(m, name) for name in fields} == fields
