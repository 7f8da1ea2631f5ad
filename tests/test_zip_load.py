"""The ZIP load kind (mgflow.kinds.zip_load, ``model: zip`` of the unbalanced YAML loads).

Truths: its written derivative against central differences of its law; a ZIP load solves node by
node to the same network with its three parts as three loads (a power load with alpha = beta = 2,
a current load, a power load with alpha = beta = 0); a ZIP case solves node by node to OpenDSS's
model 8 (ZIPV, solved by dss-python) with its cut-off off and its band wide enough that every load
is inside it, where Load.pas's law is the pure ZIP law; shares that do not sum to 1 (within 1e-9)
or a share left out are refused naming the file, table, row and key, exit 2 from ``mgflow solve``.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from kind_differences import law_differences
from unbalanced_opendss import opendss_solve

from mgflow.case import schema
from mgflow.case.unbalanced import circuit_from_data
from mgflow.cli import main
from mgflow.errors import CaseError
from mgflow.kinds import opendss_loads, zip_load
from mgflow.unbalanced.build import build_network, solve_network

KIND = zip_load.KIND
SHARES = zip_load.PARAMETERS
TOL_PU = 1e-6

_SHARE = st.floats(-1.5, 2.5)


@st.composite
def _shares(draw: st.DrawFn) -> tuple[float, ...]:
    """Six shares, each axis's three summing to 1 (one of them may be negative)."""
    out: list[float] = []
    for _ in range(2):
        z, i = draw(_SHARE), draw(_SHARE)
        out += [z, i, 1.0 - z - i]
    return tuple(out)


@settings(max_examples=100, deadline=None)
@given(v=st.floats(0.3, 1.5), p=st.floats(-2.0, 2.0), q=st.floats(-2.0, 2.0), shares=_shares())
def test_the_written_derivative_is_the_central_difference_of_the_law(v, p, q, shares):
    written = KIND.derivative(v, 1.0, p, q, *shares)
    by_difference = law_differences(KIND, v, 1.0, p, q, shares)
    np.testing.assert_allclose(np.asarray(written, dtype=float), by_difference, rtol=1e-6, atol=1e-7)
    value_and_slope = KIND.law_and_slope(v, 1.0, p, q, *shares)
    assert value_and_slope == (*KIND.law(v, 1.0, p, q, *shares), *written[:2])


@settings(max_examples=50, deadline=None)
@given(p=st.floats(-2.0, 2.0), q=st.floats(-2.0, 2.0), shares=_shares())
def test_a_zip_load_draws_its_rated_power_at_1_pu(p, q, shares):
    np.testing.assert_allclose(KIND.law(1.0, 1.0, p, q, *shares), (p, q), rtol=1e-12, atol=1e-12)


# --- a feeder with ZIP loads --------------------------------------------------------------------

E_LL_KV = 12.47
# (id, bus phases, conn, kV, kW, kvar, ZIP shares of P then Q)
LOADS = (
    ("y3", "abc", "wye", 12.47, 2400.0, 1000.0, (0.3, 0.3, 0.4, 0.5, 0.2, 0.3)),
    ("y1", "b", "wye", 7.2, 1200.0, 400.0, (1.2, -0.5, 0.3, 0.1, 0.6, 0.3)),
    ("d1", "ca", "delta", 12.47, 900.0, 500.0, (0.0, 1.0, 0.0, 0.7, -0.2, 0.5)),
)
OPENDSS_NODES = {"abc": ".1.2.3", "b": ".2", "ca": ".3.1"}


def _zip_row(row_id: str, phases: str, conn: str, kv: float, kw: float, kvar: float, shares: tuple[float, ...]):
    return {"id": row_id, "bus": "r", "phases": phases, "conn": conn, "v_kv": kv, "p_kw": kw, "q_kvar": kvar,
            "model": "zip", **dict(zip(SHARES, shares, strict=True))}  # fmt: skip


def _case(loads: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "mgflow": 1, "name": "zip", "base": {"f_hz": 60, "v_kv": E_LL_KV, "v_bases_kv": [E_LL_KV]},
        "buses": [{"id": "s"}, {"id": "r"}],
        "sources": [{"id": "source", "bus": "s", "kind": "slack", "v_kv": E_LL_KV, "v_pu": 1.0, "mvasc3_mva": 150,
                     "mvasc1_mva": 120}],
        "lines": [{"id": "l1", "from": "s", "to": "r", "length_km": 4.0, "r1_ohm_per_km": 0.25,
                   "x1_ohm_per_km": 0.45, "r0_ohm_per_km": 0.6, "x0_ohm_per_km": 1.4, "c1_nf_per_km": 9.0,
                   "c0_nf_per_km": 4.0}],
        "loads": loads,
    }  # fmt: skip


def _zip_case() -> dict[str, Any]:
    return _case([_zip_row(*load) for load in LOADS])


def _three_parts_case() -> dict[str, Any]:
    """Each ZIP load as three loads: its impedance part (power, alpha = beta = 2), its current part
    (current) and its power part (power, alpha = beta = 0)."""
    rows = []
    for row_id, phases, conn, kv, kw, kvar, s in LOADS:
        common = {"bus": "r", "phases": phases, "conn": conn, "v_kv": kv}
        rows += [
            {"id": f"{row_id}z", **common, "p_kw": kw * s[0], "q_kvar": kvar * s[3], "alpha": 2, "beta": 2},
            {"id": f"{row_id}i", **common, "p_kw": kw * s[1], "q_kvar": kvar * s[4], "model": "current"},
            {"id": f"{row_id}p", **common, "p_kw": kw * s[2], "q_kvar": kvar * s[5], "alpha": 0, "beta": 0},
        ]
    return _case(rows)


def _voltages(data: dict[str, Any]) -> dict[str, complex]:
    return solve_network(build_network(circuit_from_data(data, "case.yaml")), 1e-12).voltages()


def test_a_zip_load_is_its_three_parts_as_three_loads_node_by_node() -> None:
    by_zip, by_parts = _voltages(_zip_case()), _voltages(_three_parts_case())
    assert set(by_zip) == set(by_parts)
    base_v = E_LL_KV * 1e3 / math.sqrt(3.0)
    worst = max(abs(by_zip[n] - by_parts[n]) for n in by_zip) / base_v
    assert worst <= 1e-10, worst
    drop = max(abs(by_zip[n] - by_zip[n.replace("r.", "s.")]) for n in by_zip if n.startswith("r.")) / base_v
    assert drop > 1e-2, "the loads move the voltages: the comparison sees their laws"


VMINPU, VMAXPU = 0.7, 1.3  # OpenDSS's band, wide enough that each load is inside it


def _script() -> str:
    loads = "".join(
        f"new load.{row_id} bus1=r{OPENDSS_NODES[phases]} phases={len(phases) if conn == 'wye' else 1} conn={conn} "
        f"kv={kv!r} kw={kw!r} kvar={kvar!r} model=8 zipv=[{' '.join(repr(x) for x in s)} 0] "
        f"vminpu={VMINPU} vmaxpu={VMAXPU}\n"
        for row_id, phases, conn, kv, kw, kvar, s in LOADS
    )
    return (
        f"clear\nnew circuit.zip basekv={E_LL_KV} pu=1.0 angle=0 mvasc3=150 mvasc1=120\n"
        "new line.l1 bus1=sourcebus bus2=r length=4 units=km r1=0.25 x1=0.45 r0=0.6 x0=1.4 c1=9 c0=4\n"
        f"{loads}set voltagebases=[{E_LL_KV}]\ncalcvoltagebases\nsolve\n"
    )


def test_a_zip_case_solves_to_opendss_zipv_inside_its_band(tmp_path: Path) -> None:
    script = tmp_path / "dss" / "zip.dss"
    script.parent.mkdir()
    script.write_text(_script())
    truth = opendss_solve(script, tmp_path / "run")
    assert truth.converged
    data = _zip_case()
    data["buses"][0]["id"] = data["sources"][0]["bus"] = data["lines"][0]["from"] = "sourcebus"
    mine = _voltages(data)
    assert set(mine) == set(truth.voltages_v)
    worst = max(abs(mine[n] - v) / truth.base_v[n] for n, v in truth.voltages_v.items())
    assert worst <= TOL_PU, worst
    # each load's |V| on its own base is inside OpenDSS's band, where ZIPV is the ZIP law
    v = truth.voltages_v
    across = {"y3": [v["r.1"], v["r.2"], v["r.3"]], "y1": [v["r.2"]], "d1": [v["r.3"] - v["r.1"]]}
    for row_id, _, conn, kv, *_ in LOADS:
        base = kv * 1e3 / (math.sqrt(3.0) if conn == "wye" and row_id == "y3" else 1.0)
        assert all(VMINPU + 0.05 < abs(x) / base < VMAXPU - 0.05 for x in across[row_id]), row_id


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        ({"zip_p_p": 0.5}, "zip_z_p", "the shares of P sum to 1"),
        ({"zip_i_q": 0.2 + 2e-9}, "zip_z_q", "the shares of Q sum to 1"),
        ({"zip_p_q": None}, "zip_p_q", "model: zip takes zip_p_q"),
        ({"p_kw": None, "q_kvar": None}, "p_kw", "model: zip takes p_kw and/or q_kvar"),
    ],
)
def test_shares_that_do_not_sum_to_1_are_refused_naming_the_row_and_key(change, key, words) -> None:
    data = _zip_case()
    row = data["loads"][0]
    for k, value in change.items():
        if value is None:
            del row[k]
        else:
            row[k] = value
    with pytest.raises(CaseError) as err:
        circuit_from_data(data, "case.yaml")
    assert (err.value.file, err.value.table, err.value.row, err.value.key) == ("case.yaml", "loads", "y3", key)
    assert words in err.value.message


def test_shares_within_1e_9_of_summing_to_1_are_taken() -> None:
    data = _zip_case()
    data["loads"][0]["zip_p_p"] += 0.9e-9
    (load, *_) = circuit_from_data(data, "case.yaml").injections
    assert load.parameters[2] == 0.4 + 0.9e-9


def test_a_zip_load_takes_only_its_keys_and_the_others_not_its_shares() -> None:
    data = _zip_case()
    data["loads"][0]["alpha"] = 2.0
    with pytest.raises(CaseError, match="model zip does not take alpha"):
        circuit_from_data(data, "case.yaml")
    other = copy.deepcopy(_three_parts_case())
    other["loads"][0]["zip_z_p"] = 1.0
    with pytest.raises(CaseError, match="model power does not take zip_z_p"):
        circuit_from_data(other, "case.yaml")


def test_bad_shares_exit_2_from_mgflow_solve(tmp_path: Path) -> None:
    data = _zip_case()
    data["loads"][1]["zip_p_p"] = 0.0
    case = tmp_path / "case.yaml"
    case.write_text(yaml.safe_dump(data))
    run = CliRunner().invoke(main, ["solve", str(case)])
    assert run.exit_code == 2 and "loads[y1].zip_z_p" in run.output


def test_the_unbalanced_loads_table_takes_the_zip_keys_from_the_kind() -> None:
    loads = schema.UNBALANCED_CASE.child("loads")
    assert "zip" in loads.child("model").choices
    for name in SHARES:
        assert loads.child(name) == zip_load.KIND.keys[2 + SHARES.index(name)]


def test_an_opendss_zipv_row_without_its_seven_values_is_refused_not_crashed() -> None:
    """The kinds' own rules apply to unbalanced rows (the class the ZIP shares belong to): a ZIPV
    row lacking a value is a CaseError naming it, not a float() of None."""
    data = _zip_case()
    row = {k: v for k, v in data["loads"][0].items() if not k.startswith("zip_")}
    data["loads"][0] = row | {"model": "opendss_zipv", **dict.fromkeys(opendss_loads.ZIPV[:6], 0.3)}
    with pytest.raises(CaseError) as err:
        circuit_from_data(data, "case.yaml")
    assert (err.value.table, err.value.row, err.value.key) == ("loads", "y3", "zipv_vcutoff_pu")
