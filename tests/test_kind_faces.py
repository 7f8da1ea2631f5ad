"""Every registered unit and source kind, face by face: its time-domain stamp and its
equilibrium agree (the model's own state derivative vanishes at the kind's equilibrium), the
registry is complete (every kind has every face, every kind module is registered) and a
study refuses a kind it does not take, by the registry, with a typed error (exit 2)."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import mgflow
from mgflow import kinds
from mgflow.case import schema
from mgflow.case.model import Case
from mgflow.cli import main
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.operating_point import accurate_power_flow, power_flow_point
from mgflow.errors import CaseError
from mgflow.kinds import line_models, source_base
from mgflow.kinds.base import LoadKind
from mgflow.kinds.source_base import SourceKind
from mgflow.kinds.unit_base import NU, UnitKind
from tests.conftest import make_case

# Round-off of the power flow (tol 1e-12 p.u.) through each state's equation: a derivative is
# compared with its row of the model's Jacobian times the states' size.
ROUND_OFF = 1e-11


def _unit(dg_id: str, bus: str, control: str, **extra: Any) -> dict[str, Any]:
    """The laboratory's 2.5 kVA inverter (thesis Table 3.1-3.2) behind its feeder."""
    return {
        "id": dg_id,
        "bus": bus,
        "control": control,
        "kp": 1.25e-5,
        "kq": 1.0e-3,
        "v_set_pu": 1.0,
        "s_max_kva": 2.5,
        "filter": {"r_ohm": 0.1, "l_mh": 1.25, "c_uf": 27},
        "feeder": {"r_ohm": 0.1, "l_mh": 1.25},
        **extra,
    }


def _two_buses(**tables: Any) -> Case:
    return make_case(
        buses=[{"id": "B1"}, {"id": "B2"}],
        lines=[{"id": "L12", "from": "B1", "to": "B2", "r_ohm": 0.45, "l_mh": 1.45}],
        **tables,
    )


# A frequency-dependent load, so that a droop island settles off f* (the kinds' frequency
# faces then carry the equilibrium) and an impedance load.
_LOADS = [
    {"id": "P2", "bus": "B2", "p_kw": 1.5, "q_kvar": 0.8, "alpha": 1.0, "kpf": 1.0},
    {"id": "R1", "bus": "B1", "r_ohm": 119},
]


def _droop() -> Case:
    return _two_buses(loads=_LOADS, dgs=[_unit("DG1", "B1", "droop"), _unit("DG2", "B2", "droop", kp=2.5e-5)])


def _hierarchical() -> Case:
    """DG1 under a voltage restoration, DG2 under none (its restoration face's other case)."""
    return _two_buses(
        loads=_LOADS,
        dgs=[_unit("DG1", "B1", "hierarchical"), _unit("DG2", "B2", "hierarchical", kp=2.5e-5)],
        secondary={
            "frequency": {"bus": "B2", "kp": 0.02, "ki": 4.0, "angle0_deg": 10.0},
            "voltage": [{"bus": "B1", "v_ref_pu": 1.01, "kp": 0.2, "ki": 4.0, "dgs": ["DG1"]}],
        },
    )


def _slack() -> Case:
    return _two_buses(
        loads=_LOADS,
        sources=[{"id": "GRID", "bus": "B1", "kind": "slack", "v_pu": 1.02, "angle_deg": 5.0}],
        dgs=[_unit("DG2", "B2", "droop", p_set_kw=0.5)],
    )


def _pv() -> Case:
    """In a droop island: its P controller's integrator holds the island's frequency."""
    return _two_buses(
        loads=_LOADS,
        sources=[{"id": "BAT", "bus": "B2", "kind": "pv", "p_kw": 0.6, "v_pu": 1.0, "p_control": {"kp": 2.0}}],
        dgs=[_unit("DG1", "B1", "droop")],
    )


def _pq() -> Case:
    return _two_buses(
        loads=_LOADS,
        sources=[{"id": "ROOF", "bus": "B2", "kind": "pq", "p_kw": 0.7, "q_kvar": -0.2}],
        dgs=[_unit("DG1", "B1", "droop")],
    )


UNIT_CASES: dict[str, Callable[[], Case]] = {"droop": _droop, "hierarchical": _hierarchical}
SOURCE_CASES: dict[str, Callable[[], Case]] = {"slack": _slack, "pv": _pv, "pq": _pq}


def _scaled_derivatives(case: Case) -> tuple[Any, Any, Any]:
    """The model's (f, g) at the power flow's equilibrium, each row over its Jacobian row's
    largest entry times the states' size; and the model, and its point."""
    model = build_model(case)
    x, z = power_flow_point(model, accurate_power_flow(case))
    f, g = model.derivatives(x, z, model.p_nominal)
    fx, fz, gx, gz = model.jacobian_blocks(x, z, model.p_nominal)
    size = max(1.0, float(np.abs(np.concatenate([x, z])).max()))

    def row_scale(a: Any, b: Any) -> Any:
        rows = np.maximum(abs(a).max(axis=1).toarray().ravel(), abs(b).max(axis=1).toarray().ravel())
        return np.maximum(rows, 1.0) * size

    return (f / row_scale(fx, fz), g / row_scale(gx, gz) if len(g) else g), model, x


def test_every_registered_kind_has_a_case_here():
    """A new kind registers here too: its truth below is what its faces must meet."""
    assert set(UNIT_CASES) == set(kinds.UNIT_KINDS)
    assert set(SOURCE_CASES) == set(kinds.SOURCE_KINDS)


@pytest.mark.parametrize("name", sorted(UNIT_CASES))
def test_a_unit_kind_is_at_rest_at_its_equilibrium(name):
    case = UNIT_CASES[name]()
    assert {dg["control"] for dg in case.dgs} == {name}
    (f, g), _, _ = _scaled_derivatives(case)
    assert np.abs(f).max() < ROUND_OFF and (not len(g) or np.abs(g).max() < ROUND_OFF)
    # A kind whose P law reads the frequency lets the island settle off f* (the load's kpf):
    # its frequency face then carries the equilibrium; the restoration brings it back to f*.
    nu = mgflow.solve(case).frequency_hz / 50.0
    assert (abs(nu - 1.0) > 1e-5) == (kinds.UNIT_KINDS[name].variable == NU)


@pytest.mark.parametrize("name", sorted(SOURCE_CASES))
def test_a_source_kind_is_at_rest_at_its_equilibrium(name):
    case = SOURCE_CASES[name]()
    (src,) = case.sources
    assert src["kind"] == name
    (f, g), model, x = _scaled_derivatives(case)
    assert np.abs(f).max() < ROUND_OFF and (not len(g) or np.abs(g).max() < ROUND_OFF)
    # The kind's own states are in the model (a slack has none) and carry the equilibrium.
    own = [state for state in model.state_names if state.startswith(f"{src['id']}.")]
    assert bool(own) == (name != "slack")
    if name == "pv":
        # Off f*, the integrator is what holds the pv source's frequency at the island's.
        assert abs(x[model.state_index[f"{src['id']}.xi"]]) > 1e-6


def test_every_kind_has_every_face():
    for kind in [*kinds.UNIT_KINDS.values(), *kinds.SOURCE_KINDS.values(), *kinds.LOAD_KINDS.values()]:
        for face in dataclasses.fields(kind):
            value = getattr(kind, face.name)
            assert value is not None or face.name == "held_at_q_limit", (kind.name, face.name)
            if "Callable" in str(face.type) or face.type in ("Voltage", "Injected"):
                assert callable(value), (kind.name, face.name)
    for kind in [*kinds.UNIT_KINDS.values(), *kinds.SOURCE_KINDS.values()]:
        assert kind.studies and kind.studies <= line_models.ALL_STUDIES
        assert line_models.POWER_FLOW in kind.studies  # the power flow's faces are every kind's
    assert all(kinds.UNIT_CODES[kind.code] is kind for kind in kinds.UNIT_KINDS.values())


def test_the_source_kinds_faces_agree_with_what_they_hold():
    """A kind holding |V| has a voltage face and drives no current; one holding none drives
    one; a kind with reactive limits is held at one as a kind that injects fixed P and Q."""
    for kind in kinds.SOURCE_KINDS.values():
        assert kind.fixes_v or not kind.fixes_angle
        assert (kind.voltage is source_base.holds_no_voltage) == (not kind.fixes_v), kind.name
        assert (kind.current is source_base.drives_no_current) == kind.fixes_v, kind.name
        assert (kind.injected is source_base.drives_none) == kind.fixes_v, kind.name
        assert kind.q_limited == (kind.held_at_q_limit is not None), kind.name
        if kind.held_at_q_limit is not None:
            held = kinds.SOURCE_KINDS[kind.held_at_q_limit]
            assert not held.fixes_v and "q_kvar" in held.keys


def _kind_modules() -> dict[str, object]:
    found = {}
    for info in pkgutil.iter_modules(kinds.__path__):
        module = importlib.import_module(f"mgflow.kinds.{info.name}")
        kind = getattr(module, "KIND", None)
        if kind is not None:
            found[info.name] = kind
    return found


def test_every_kind_module_is_registered():
    registered = [*kinds.UNIT_KINDS.values(), *kinds.SOURCE_KINDS.values(), *kinds.LOAD_KINDS.values()]
    registered += schema.UNBALANCED_LOAD_MODELS.values()  # the phase power flow's loads (zip: there alone)
    modules = _kind_modules()
    assert modules, "no kind module found"
    for module, kind in modules.items():
        assert isinstance(kind, UnitKind | SourceKind | LoadKind), module
        assert any(kind is other for other in registered), f"mgflow/kinds/{module}.py is not registered"


def test_a_face_takes_what_its_formulation_passes():
    """The faces' arity, against the call sites' (a mismatch would fail only in a study)."""
    arity = {"voltage": 4, "current": 3, "control": 3, "injected": 3, "equilibrium": 2, "injection": 2}
    for kind in kinds.SOURCE_KINDS.values():
        for face, n in arity.items():
            assert len(inspect.signature(getattr(kind, face)).parameters) == n, (kind.name, face)
    for kind in kinds.UNIT_KINDS.values():
        assert len(inspect.signature(kind.frequency).parameters) == 5
        assert len(inspect.signature(kind.voltage_reference).parameters) == 5


def _without(monkeypatch: pytest.MonkeyPatch, registry: dict[str, Any], name: str, study: str) -> None:
    kind = registry[name]
    lacking = dataclasses.replace(kind, studies=kind.studies - {study})
    monkeypatch.setitem(registry, name, lacking)
    if isinstance(kind, UnitKind):
        monkeypatch.setitem(kinds.UNIT_CODES, kind.code, lacking)


def _eopf(case: Case) -> object:
    from mgflow.opf.model import build

    return build(case)


def _scan(case: Case) -> object:
    from mgflow.scan.network import scan_network

    return scan_network(case)


# Every study that takes a subset of the kinds, by its entry point.
REFUSERS: dict[str, Callable[[Case], object]] = {
    line_models.TIME_DOMAIN: build_model,
    line_models.PSS: lambda case: build_model(case, stationary=True),
    line_models.EOPF: _eopf,
    line_models.SCAN: _scan,
}


@pytest.mark.parametrize("study", sorted(REFUSERS))
@pytest.mark.parametrize("name", sorted(SOURCE_CASES))
def test_a_study_refuses_a_source_kind_it_does_not_take(monkeypatch, study, name):
    case = SOURCE_CASES[name]()
    _without(monkeypatch, kinds.SOURCE_KINDS, name, study)
    with pytest.raises(CaseError) as info:
        REFUSERS[study](case)
    error = info.value
    assert (error.table, error.row, error.key) == ("sources", case.sources[0]["id"], "kind")
    assert study in error.message and name in error.message


@pytest.mark.parametrize("name", sorted(UNIT_CASES))
@pytest.mark.parametrize("study", [line_models.TIME_DOMAIN, line_models.SCAN])
def test_a_study_refuses_a_unit_kind_it_does_not_take(monkeypatch, name, study):
    case = UNIT_CASES[name]()
    _without(monkeypatch, kinds.UNIT_KINDS, name, study)
    with pytest.raises(CaseError) as info:
        REFUSERS[study](case)
    assert (info.value.table, info.value.row, info.value.key) == ("dgs", "DG1", "control")
    assert "DG1, DG2" in info.value.message  # every unit of the refused kind


def test_the_eopf_refuses_hierarchical_units_by_the_registry():
    """The registry's own refusal: the EOPF chooses droop settings."""
    assert line_models.EOPF not in kinds.UNIT_KINDS["hierarchical"].studies
    with pytest.raises(CaseError, match="it takes control: droop") as info:
        _eopf(_hierarchical())
    assert (info.value.table, info.value.row) == ("dgs", "DG1")


def test_a_refused_kind_exits_2_from_the_command_line(monkeypatch, tmp_path):
    _without(monkeypatch, kinds.SOURCE_KINDS, "pq", line_models.TIME_DOMAIN)
    path = tmp_path / "pq.yaml"
    path.write_text(yaml.safe_dump(_pq().to_dict()))
    result = CliRunner().invoke(main, ["modes", str(path)])
    assert result.exit_code == 2, result.output
    assert "sources" in result.output and "ROOF" in result.output


def _behind_line(source: dict[str, Any]) -> Case:
    return make_case(
        buses=[{"id": "B0"}, {"id": "B1"}],
        lines=[{"id": "L", "from": "B0", "to": "B1", "r_ohm": 0.05, "x_ohm": 0.3}],
        sources=[{"id": "GRID", "bus": "B0", "kind": "slack", "v_pu": 1.0}, {"id": "G1", "bus": "B1", **source}],
        loads=[{"id": "P1", "bus": "B1", "p_kw": 4.0, "q_kvar": 1.0}],
    )


def test_a_source_held_at_its_reactive_limit_keeps_only_its_new_kinds_keys():
    """A pv source with its time-domain P controller (p_control, a key pq does not read) held
    at q_max: the same power flow as the pq source written by hand at that limit."""
    from mgflow.pf.solve import solve_with_q_limits

    held = solve_with_q_limits(
        _behind_line({"kind": "pv", "p_kw": 2.0, "v_pu": 1.05, "q_max_kvar": 1.0, "p_control": {"kp": 2.0}})
    )
    by_hand = mgflow.solve(_behind_line({"kind": "pq", "p_kw": 2.0, "q_kvar": 1.0}))
    assert held.sources["G1"]["q_kvar"] == pytest.approx(1.0, abs=1e-9)
    assert held.buses["B1"]["v_pu"] == pytest.approx(by_hand.buses["B1"]["v_pu"], abs=1e-12)
    assert any("(pv -> pq)" in warning for warning in held.warnings)
