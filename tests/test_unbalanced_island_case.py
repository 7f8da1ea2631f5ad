"""Unbalanced YAML cases with grid-forming units (issue 24): written balanced, they solve to the
positive-sequence power flow of the same case written for it; unbalanced, to the island
equations' own truths (tests/test_unbalanced_island.py)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

import mgflow
from mgflow.unbalanced.feeder import solve_feeder

CASES = Path(__file__).resolve().parents[1] / "cases"


def _as_unbalanced(balanced: dict[str, Any]) -> dict[str, Any]:
    """A balanced case with RL lines, impedance and power loads and units with feeders, written
    in the unbalanced tables: lines by sequence data with r0 = r1, x0 = x1 and no earth terms,
    an impedance load as a power load of exponent 2 at its rated power, each unit on a, b, c."""
    f_hz, v_kv = balanced["base"]["f_hz"], balanced["base"]["v_kv"]
    w = 2 * math.pi * f_hz
    lines = []
    for line in balanced["lines"]:
        r, x = line["r_ohm"], w * 1e-3 * line["l_mh"]
        lines.append({"id": line["id"], "from": line["from"], "to": line["to"], "length_km": 1.0,
                      "r1_ohm_per_km": r, "x1_ohm_per_km": x, "r0_ohm_per_km": r, "x0_ohm_per_km": x,
                      "rg_ohm_per_km": 0.0, "xg_ohm_per_km": 0.0})  # fmt: skip
    loads = []
    for load in balanced["loads"]:
        if "r_ohm" in load:
            loads.append({"id": load["id"], "bus": load["bus"], "p_kw": v_kv**2 / load["r_ohm"] * 1e3, "alpha": 2.0,
                          "beta": 2.0})  # fmt: skip
        else:
            loads.append({k: load[k] for k in ("id", "bus", "p_kw", "q_kvar")})
    units = [{k: v for k, v in dg.items() if k != "efficiency"} for dg in balanced["dgs"]]
    base = {"f_hz": f_hz, "v_kv": v_kv, "v_bases_kv": [v_kv]}
    buses = [{"id": b["id"]} for b in balanced["buses"]]
    case = {"mgflow": 1, "name": balanced["name"], "base": base, "buses": buses, "lines": lines, "loads": loads,
            "dgs": units}  # fmt: skip
    return case | ({"secondary": balanced["secondary"]} if "secondary" in balanced else {})


def _hierarchical(data: dict[str, Any]) -> dict[str, Any]:
    """lab_3dg's units under secondary control: frequency restored on PCC2's angle, PCC1's
    voltage restored by DG1 and DG2 (DG3 in no voltage controller)."""
    dgs = [dg | {"control": "hierarchical"} for dg in data["dgs"]]
    secondary = {"frequency": {"bus": "PCC2", "ki": 4.0, "angle0_deg": 90.0},
                 "voltage": [{"bus": "PCC1", "v_ref_pu": 0.99, "ki": 4.0, "dgs": ["DG1", "DG2"]}]}  # fmt: skip
    return data | {"dgs": dgs, "secondary": secondary}


@pytest.mark.parametrize("control", ["droop", "hierarchical"])
def test_a_balanced_island_written_unbalanced_is_its_positive_sequence(tmp_path: Path, control: str) -> None:
    """lab_3dg: three units behind feeders, RL lines, impedance and power loads; droop (the
    frequency an unknown) or hierarchical (restored frequency and voltage)."""
    data = yaml.safe_load((CASES / "lab_3dg.yaml").read_text())
    if control == "hierarchical":
        data = _hierarchical(data)
    balanced = mgflow.solve(mgflow.Case.from_dict(data), tol=1e-12)
    path = tmp_path / "lab_3dg_phases.yaml"
    path.write_text(yaml.safe_dump(_as_unbalanced(data)))
    result = solve_feeder(path)
    assert result.frequency_hz == pytest.approx(balanced.frequency_hz, rel=1e-12)
    nodes = {row["id"]: row for row in result.to_dict()["nodes"]}
    v_phase_kv = data["base"]["v_kv"] / math.sqrt(3)
    for bus in balanced.buses:
        for k in (1, 2, 3):
            node = nodes[f"{bus['id']}.{k}"]
            got = node["v_kv"] * np.exp(1j * np.deg2rad(node["angle_deg"]))
            want = bus["v_pu"] * v_phase_kv * np.exp(1j * (np.deg2rad(bus["angle_deg"]) - 2 * np.pi / 3 * (k - 1)))
            assert abs(got - want) < 1e-10 * v_phase_kv
    units = {row["id"]: row for row in result.to_dict()["units"]}
    for dg in balanced.dgs:
        row = units[f"DG.{dg['id']}"]
        assert row["p_kw"] == pytest.approx(dg["p_kw"], rel=1e-9)
        assert row["q_kvar"] == pytest.approx(dg["q_kvar"], rel=1e-9, abs=1e-9)
        assert row["i2_a"] < 1e-9 and row["p2_kw"] == pytest.approx(0.0, abs=1e-12)


def _renamed(data: dict[str, Any], suffix: str) -> dict[str, Any]:
    """A copy of a case's buses and elements with every id and bus named apart."""

    def row(r: dict[str, Any]) -> dict[str, Any]:
        out = dict(r)
        for key in ("id", "bus", "from", "to"):
            if key in out:
                out[key] = f"{out[key]}{suffix}"
        return out

    return {t: [row(r) for r in data[t]] for t in ("buses", "lines", "loads", "dgs")}


def test_two_islands_each_solve_at_their_own_frequency_as_the_balanced_path_does(tmp_path: Path) -> None:
    """lab_3dg twice, the second with heavier loads, in one case and no branch between: each
    island's frequency and voltages equal the balanced power flow's islands' (it solves them one
    by one too)."""
    data = yaml.safe_load((CASES / "lab_3dg.yaml").read_text())
    data.pop("opf", None)
    heavy = _renamed(data, "_2")
    for load in heavy["loads"]:
        load.update({"p_kw": 2.0 * load["p_kw"], "q_kvar": 1.2 * load["q_kvar"]} if "p_kw" in load else
                    {"r_ohm": 0.7 * load["r_ohm"]})  # fmt: skip
    both = data | {t: data[t] + heavy[t] for t in ("buses", "lines", "loads", "dgs")}
    balanced = mgflow.solve(mgflow.Case.from_dict(both), tol=1e-12)
    path = tmp_path / "two.yaml"
    path.write_text(yaml.safe_dump(_as_unbalanced(both)))
    result = solve_feeder(path).to_dict()
    assert [i["frequency_hz"] for i in result["islands"]] == pytest.approx(
        [i["frequency_hz"] for i in balanced.islands], rel=1e-12
    )
    assert result["islands"][0]["frequency_hz"] != pytest.approx(result["islands"][1]["frequency_hz"], rel=1e-6)
    nodes = {row["id"]: row for row in result["nodes"]}
    v_phase_kv = data["base"]["v_kv"] / math.sqrt(3)
    for bus in balanced.buses:
        node = nodes[f"{bus['id']}.1"]
        assert node["v_kv"] == pytest.approx(bus["v_pu"] * v_phase_kv, rel=1e-10)
