"""``buses[].ground``: a neutral earthed through an impedance, against the loop's closed form."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mgflow.case.unbalanced import circuit_from_data
from mgflow.errors import CaseError
from mgflow.unbalanced.regcontrol import solve_regulated

E_LL_KV = 12.47


def _case(ground: dict[str, float], zs: complex, zl_km: complex, load: tuple[float, float]) -> dict[str, Any]:
    return {
        "mgflow": 1,
        "name": "grounded neutral",
        "base": {"f_hz": 60, "v_kv": E_LL_KV},
        "buses": [{"id": "s"}, {"id": "r", "phases": "an", "ground": ground}],
        "sources": [
            {"id": "grid", "bus": "s", "kind": "slack", "r1_ohm": zs.real, "x1_ohm": zs.imag, "r0_ohm": zs.real,
             "x0_ohm": zs.imag},
        ],
        "lines": [
            {"id": "l1", "from": "s", "to": "r", "phases": "a", "length_km": 1.0, "r1_ohm_per_km": zl_km.real,
             "x1_ohm_per_km": zl_km.imag},
        ],
        "loads": [{"id": "ld", "bus": "r", "phases": "an", "v_kv": 7.2, "p_kw": load[0], "q_kvar": load[1],
                   "alpha": 2, "beta": 2}],
    }  # fmt: skip


@given(
    rg=st.floats(0.1, 50.0),
    xg=st.one_of(st.just(0.0), st.floats(0.01, 20.0)),
    zs=st.tuples(st.floats(0.05, 2.0), st.floats(0.1, 6.0)),
    load=st.tuples(st.floats(10.0, 2000.0), st.one_of(st.just(0.0), st.floats(1.0, 800.0))),
)
def test_a_load_to_a_neutral_earthed_through_an_impedance_is_the_loop_s_closed_form(
    rg: float, xg: float, zs: tuple[float, float], load: tuple[float, float]
) -> None:
    """Phase a's EMF drives one loop: the source (Z1 = Z0, so a phase's own impedance is Zs and
    no mutual), the line, the load's impedance and the ground's, back through the earth:
    I = E / (Zs + Zl + Z_load + Zg); the neutral sits at I Zg, phase a at I (Z_load + Zg)."""
    z_s, z_l = complex(*zs), complex(0.3, 0.8)
    circuit = circuit_from_data(_case({"r_ohm": rg, "x_ohm": xg}, z_s, z_l, load), "<test>")
    v = solve_regulated(circuit).solution.voltages()
    v_base = next(i.v_base_v for i in circuit.injections)
    z_load = v_base**2 / complex(load[0] * 1e3, -load[1] * 1e3)
    z_g = complex(rg, xg)
    e = E_LL_KV * 1e3 / math.sqrt(3.0)
    i = e / (z_s + z_l + z_load + z_g)
    assert abs(v["r.4"] - i * z_g) <= 1e-9 * e
    assert abs(v["r.1"] - i * (z_load + z_g)) <= 1e-9 * e


@pytest.mark.parametrize(
    ("phases", "ground", "words"),
    [("a", {"r_ohm": 5.0}, "need n"), ("an", {"r_ohm": 0.0, "x_ohm": 0.0}, "zero impedance")],
)
def test_a_ground_without_a_neutral_or_of_no_impedance_is_named(
    phases: str, ground: dict[str, float], words: str
) -> None:
    data = _case(ground, complex(0.5, 2.0), complex(0.3, 0.8), (100.0, 20.0))
    data["buses"][1]["phases"] = phases
    data["loads"][0]["phases"] = phases
    with pytest.raises(CaseError) as caught:
        circuit_from_data(data, "case.yaml")
    assert (caught.value.table, caught.value.row, caught.value.key) == ("buses", "r", "ground")
    assert words in str(caught.value)
