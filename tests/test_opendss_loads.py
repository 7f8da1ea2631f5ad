"""OpenDSS's load models 1-8 (mgflow.kinds.opendss_loads), one truth each: OpenDSS itself
(dss-python) drawing its load's power at |V| from 0.3 to 1.2 p.u., the written derivative
against central differences, the jumps at the band's edges against Load.pas's closed forms,
and the rated power at 1 p.u."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from kind_differences import law_differences

from mgflow.kinds import opendss_loads
from mgflow.kinds.base import LoadKind

dss = pytest.importorskip("dss")

KINDS = opendss_loads.OPENDSS_LOAD_KINDS
DEFAULT_BAND = (opendss_loads.VMINPU, opendss_loads.VMAXPU, opendss_loads.VLOWPU)
DEFAULT_CVR = (opendss_loads.CVRWATTS, opendss_loads.CVRVARS)
DEFAULT_ZIPV = (0.3, 0.3, 0.4, 0.5, 0.2, 0.3, 0.0)  # OpenDSS has none: ZIPV must be given

# (connection, phases, kV, bus): the load's kV sets OpenDSS's base of its |V| (Load.pas's VBase):
# kV / sqrt 3 for 2- and 3-phase wye (kV line-to-line, |V| phase-to-neutral), kV itself for
# 1-phase wye (kV and |V| phase-to-neutral) and for every delta (line-to-line).
SOURCE_KV = 12.47
CONNECTIONS = {
    "wye1": ("wye", 1, SOURCE_KV / math.sqrt(3.0), "b.1"),
    "wye2": ("wye", 2, SOURCE_KV, "b.1.2"),
    "wye3": ("wye", 3, SOURCE_KV, "b.1.2.3"),
    "delta1": ("delta", 1, SOURCE_KV, "b.1.2"),
    "delta2": ("delta", 2, SOURCE_KV, "b.1.2.3"),  # open delta: 1-2 and 2-3
    "delta3": ("delta", 3, SOURCE_KV, "b.1.2.3"),
}
P_KW, Q_KVAR = 120.0, 45.0


def _parameters(
    model: int, band: tuple[float, float, float], cvr: tuple[float, float], zipv: tuple[float, ...]
) -> tuple[float, ...]:
    """The kind's parameters, in its order."""
    if model == 2:
        return ()
    if model == 4:
        return (*band, *cvr)
    if model == 8:
        return (*band, *zipv)
    return band


def _properties(model: int, parameters: tuple[float, ...]) -> str:
    """The OpenDSS load properties that set those parameters."""
    names = KINDS[model].parameters
    given = dict(zip(names, parameters, strict=True))
    text = " ".join(f"{name}={float(given[name])!r}" for name in names if not name.startswith("zipv_"))
    if model == 8:
        text += " zipv=[" + " ".join(repr(float(given[name])) for name in opendss_loads.ZIPV) + "]"
    return text


def _terminal_voltages(v: np.ndarray, connection: str, phases: int) -> np.ndarray:
    """Each phase's voltage as Load.pas's CalcVTerminalPhase takes it (wye to the grounded
    neutral, delta from conductor i to i + 1, wrapping)."""
    if connection == "wye":
        return v[:phases]
    conductors = phases + 1 if phases < 3 else phases
    return np.array([v[i] - v[(i + 1) % conductors] for i in range(phases)])


def opendss_sweep(
    model: int, connection_name: str, parameters: tuple[float, ...], targets_pu: list[float]
) -> list[tuple[np.ndarray, complex]]:
    """(|V| of each phase on the load's base, the load's total S in kVA) that OpenDSS solves
    at each source voltage in ``targets_pu``: a stiff source, a line, the load."""
    connection, phases, kv, bus = CONNECTIONS[connection_name]
    engine = dss.DSS
    engine.AllowForms = False
    text = engine.Text
    text.Command = "clear"
    for command in (
        f"new circuit.t basekv={SOURCE_KV} pu=1 phases=3 bus1=src MVAsc3=1e7 MVAsc1=1e7",
        "new line.l bus1=src bus2=b phases=3 r1=0.3 x1=0.4 r0=0.3 x0=0.4 c1=0 c0=0 length=1 units=km",
        f"new load.ld bus1={bus} phases={phases} conn={connection} kV={kv!r} kW={P_KW} kvar={Q_KVAR} "
        f"model={model} {_properties(model, parameters)}",
        "set tolerance=1e-15 maxiterations=500",
    ):
        text.Command = command
    base_v = kv * 1000.0 / (math.sqrt(3.0) if connection == "wye" and phases in (2, 3) else 1.0)
    circuit = engine.ActiveCircuit
    points = []
    for target in targets_pu:
        text.Command = f"vsource.source.pu={float(target)!r}"
        circuit.Solution.Solve()
        circuit.SetActiveElement("Load.ld")
        element = circuit.ActiveCktElement
        flat_v = np.asarray(element.Voltages, dtype=float)
        flat_s = np.asarray(element.Powers, dtype=float)
        v = _terminal_voltages(flat_v[0::2] + 1j * flat_v[1::2], connection, phases)
        points.append((np.abs(v) / base_v, complex(flat_s[0::2].sum(), flat_s[1::2].sum())))
    return points


def _sweep_targets(band: tuple[float, float, float], zipv: tuple[float, ...]) -> list[float]:
    """Source voltages whose |V| falls below vlowpu, on the ramp, in the band and above it,
    away from the edges (and about ZIPV's cutoff, where its drop-out is steep)."""
    vmin, vmax, vlow = band
    targets = [0.3, 0.9 * vlow, vlow + 0.3 * (vmin - vlow), vlow + 0.8 * (vmin - vlow)]
    targets += [vmin + 0.3 * (vmax - vmin), vmin + 0.7 * (vmax - vmin), vmax + 0.03, 1.2]
    cutoff = zipv[6]
    if cutoff > vlow + 0.02:
        targets += [cutoff - 0.004, cutoff + 0.003]
    return targets


def _region(v: float, band: tuple[float, float, float]) -> str:
    vmin, vmax, vlow = band
    return "low" if v <= vlow else "ramp" if v <= vmin else "high" if v > vmax else "band"


def _assert_as_opendss(
    model: int, connection: str, band: tuple[float, float, float], cvr: tuple[float, float], zipv: tuple[float, ...]
) -> float:
    """The law against OpenDSS at every point of the sweep; the worst relative difference."""
    kind = KINDS[model]
    parameters = _parameters(model, band, cvr, zipv)
    phases = CONNECTIONS[connection][1]
    points = opendss_sweep(model, connection, parameters, _sweep_targets(band, zipv))
    worst = 0.0
    regions = set()
    for v_pu, s_kva in points:
        p, q = kind.law(v_pu, 1.0, P_KW / phases, Q_KVAR / phases, *parameters)
        mine = complex(np.sum(p), np.sum(q))
        # OpenDSS's round-off floor: its powers in kW of a load of ~100 kW.
        assert abs(mine - s_kva) <= 1e-8 * abs(s_kva) + 1e-10 * P_KW, (model, connection, v_pu, mine, s_kva)
        if abs(s_kva) > 1e-6 * P_KW:
            worst = max(worst, abs(mine - s_kva) / abs(s_kva))
        regions.update(_region(float(v), band) for v in v_pu)
    assert regions == {"low", "ramp", "band", "high"}, regions
    return worst


@pytest.mark.parametrize("connection", list(CONNECTIONS))
@pytest.mark.parametrize("model", list(KINDS))
def test_each_model_at_opendss_defaults_draws_what_opendss_draws_from_03_to_12_pu(model, connection):
    _assert_as_opendss(model, connection, DEFAULT_BAND, DEFAULT_CVR, DEFAULT_ZIPV)


@st.composite
def _band(draw: Any) -> tuple[float, float, float]:
    vlow = draw(st.floats(0.35, 0.6))
    vmin = draw(st.floats(vlow + 0.15, 0.98))
    vmax = draw(st.floats(1.01, 1.12))
    return vmin, vmax, vlow


_CVR = st.tuples(st.sampled_from([1.0, 0.0]) | st.floats(0.0, 3.0), st.sampled_from([2.0, 3.0]) | st.floats(0.0, 4.0))


@st.composite
def _zipv(draw: Any, band: tuple[float, float, float]) -> tuple[float, ...]:
    vmin, _, vlow = band
    coefficients = draw(st.tuples(*[st.floats(-0.5, 1.5)] * 6))
    cutoff = draw(st.sampled_from([0.0]) | st.floats(vlow + 0.03, vmin - 0.03))
    return (*coefficients, cutoff)


@pytest.mark.parametrize("model", [m for m in KINDS if m != 2])
@settings(max_examples=10, deadline=None)
@given(data=st.data(), connection=st.sampled_from(list(CONNECTIONS)))
def test_each_model_with_its_parameters_drawn_draws_what_opendss_draws(model, data, connection):
    band = data.draw(_band())
    _assert_as_opendss(model, connection, band, data.draw(_CVR), data.draw(_zipv(band)))


@pytest.mark.parametrize("model", list(KINDS))
@settings(max_examples=60, deadline=None)
@given(data=st.data(), p=st.floats(-2.0, 2.0), q=st.floats(-2.0, 2.0))
def test_each_models_written_derivative_is_the_central_difference_of_its_law_off_the_edges(model, data, p, q):
    band = data.draw(_band())
    zipv = data.draw(_zipv(band))
    cutoff = zipv[6]
    # Half the draws about ZIPV's cutoff, where its drop-out is steep.
    near = st.floats(cutoff - 0.01, cutoff + 0.01) if cutoff > 0.0 else st.nothing()
    v = data.draw(st.floats(0.3, 1.2) | near)
    vmin, vmax, vlow = band
    edges = (vlow, vmin, vmax)
    assume(all(abs(v - edge) > 1e-5 for edge in edges))
    kind = KINDS[model]
    parameters = _parameters(model, band, data.draw(_CVR), zipv)
    written = kind.derivative(v, 1.0, p, q, *parameters)
    by_difference = law_differences(kind, v, 1.0, p, q, parameters, h=1e-7)
    scale = 1.0 + float(np.max(np.abs(np.asarray(written, dtype=float))))
    np.testing.assert_allclose(np.asarray(written, dtype=float), by_difference, rtol=1e-5, atol=1e-6 * scale)


def _jumps(
    model: int, band: tuple[float, float, float], cvr: tuple[float, float], zipv: tuple[float, ...]
) -> dict[float, tuple[float, float]]:
    """(F_P, F_Q) just above each edge minus at it, as Load.pas's branches give them (written
    from its branches at the edge, not from the module)."""
    vmin, vmax, vlow = band
    cw, cv = cvr
    none = (0.0, 0.0)
    if model in (1, 2, 5):
        return {vlow: none, vmin: none, vmax: none}
    if model == 3:
        return {vlow: none, vmin: (0.0, vmin**2 - 1.0), vmax: (0.0, 1.0 - vmax**2)}
    if model == 4:
        return {vlow: none, vmin: (vmin**cw - 1.0, vmin**cv - 1.0), vmax: (1.0 - vmax**cw, 1.0 - vmax**cv)}
    jump_p = vlow**2 / vmin**2 - vlow**2  # models 6 and 7: the admittance at vminpu above vlowpu
    if model == 6:
        return {vlow: (jump_p, 0.0), vmin: (0.0, 1.0 - vmin**2), vmax: (0.0, vmax**2 - 1.0)}
    if model == 7:
        return {vlow: (jump_p, 0.0), vmin: none, vmax: none}
    z_p, i_p, p_p, z_q, i_q, p_q, cutoff = zipv
    drop = 0.5 * (1.0 + math.tanh(500.0 * (vlow - cutoff))) if cutoff > 0.0 else 1.0
    # ZIPV: the whole admittance at and below vlowpu, the weighted parts times the drop-out above.
    return {
        vlow: (((z_p + i_p + p_p) * drop - 1.0) * vlow**2, ((z_q + i_q + p_q) * drop - 1.0) * vlow**2),
        vmin: none,
        vmax: none,
    }


@pytest.mark.parametrize("model", list(KINDS))
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_each_model_jumps_at_the_band_edges_as_load_pas_does_and_only_there(model, data):
    band = data.draw(_band())
    cvr = data.draw(_CVR)
    zipv = data.draw(_zipv(band))
    kind = KINDS[model]
    parameters = _parameters(model, band, cvr, zipv)
    for edge, (jump_p, jump_q) in _jumps(model, band, cvr, zipv).items():
        at = kind.law(edge, 1.0, 1.0, 1.0, *parameters)
        above = kind.law(edge * (1.0 + 1e-12), 1.0, 1.0, 1.0, *parameters)
        assert float(above[0] - at[0]) == pytest.approx(jump_p, abs=1e-9), (edge, "P")
        assert float(above[1] - at[1]) == pytest.approx(jump_q, abs=1e-9), (edge, "Q")


@pytest.mark.parametrize("model", list(KINDS))
@given(p=st.floats(-1e3, 1e3), q=st.floats(-1e3, 1e3), band=_band())
def test_each_model_draws_its_rated_power_at_1_pu(model, p, q, band):
    kind: LoadKind = KINDS[model]
    zipv = (0.2, 0.5, 0.3, 0.6, -0.1, 0.5, 0.8)  # each axis's shares sum to 1; drop-out below
    drawn = kind.law(1.0, 1.0, p, q, *_parameters(model, band, (0.8, 3.2), zipv))
    np.testing.assert_allclose(np.asarray(drawn, dtype=float), (p, q), rtol=1e-14, atol=1e-12)


def test_a_zipv_load_without_its_seven_values_is_refused_naming_each_missing_key():
    kind = KINDS[8]
    load = {"id": "L1", "model": kind.name, "p_kw": 1.0, **dict.fromkeys(opendss_loads.ZIPV[:5], 0.2)}
    errors = list(kind.validate(load, "case.yaml"))
    assert [error.key for error in errors] == list(opendss_loads.ZIPV[5:])
    assert list(kind.validate({**load, "zipv_p_q": 1.0, "zipv_vcutoff_pu": 0.0}, "case.yaml")) == []
