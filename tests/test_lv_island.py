"""The shipped European LV island (cases/lv_island.yaml, and its hierarchical variant): what a
user sees is what the units' laws say, and composing a case on a network script refuses what
it cannot mean."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from mgflow.errors import CaseError
from mgflow.unbalanced.feeder import solve_feeder

CASES = Path(__file__).resolve().parents[1] / "cases"


def _solved(name: str) -> tuple[dict[str, Any], dict[str, Any]]:
    path = CASES / name
    return yaml.safe_load(path.read_text()), solve_feeder(path).to_dict()


def test_the_droop_islands_units_hold_their_laws_at_its_frequency() -> None:
    case, result = _solved("lv_island.yaml")
    w_nom = 2 * math.pi * 50.0
    nu = result["frequency_hz"] / 50.0
    assert 49.5 < result["frequency_hz"] < 50.0  # the units share the feeder's load below f*
    units = {u["id"]: u for u in result["units"]}
    for dg in case["dgs"]:
        row = units[f"DG.{dg['id']}"]
        assert row["p_kw"] * 1e3 == pytest.approx(w_nom * (1 - nu) / dg["kp"], rel=1e-9)
        v1_ll = row["v1_pu"] * 416.0
        assert v1_ll == pytest.approx(dg["v_set_pu"] * 416.0 - dg["kq"] * row["q_kvar"] * 1e3, rel=1e-10)
        assert row["i2_a"] > 0.1 and row["i0_a"] < 1e-9  # the loads unbalance them; three-leg bridges
    delivered = sum(u["p_kw"] for u in result["units"])
    totals = result["totals"]
    assert delivered == pytest.approx(totals["load_p_kw"] + totals["loss_kw"], rel=1e-9)


def test_the_hierarchical_island_restores_frequency_and_the_middle_buses_voltage() -> None:
    case, result = _solved("lv_island_hierarchical.yaml")
    assert result["frequency_hz"] == 50.0
    restored = case["secondary"]["voltage"][0]
    bus = next(b for b in result["buses"] if b["id"] == restored["bus"])
    assert bus["v_pu"] == pytest.approx(restored["v_ref_pu"], abs=1e-10)
    p = [u["p_kw"] for u in result["units"]]
    assert max(p) - min(p) < 1e-9 * max(p)  # equal settings share equally


def _composed(tmp_path: Path, **changes: Any) -> Path:
    data = yaml.safe_load((CASES / "lv_island.yaml").read_text())
    data["network"] = str(CASES / data["network"])
    data.update(changes)
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    ("changes", "table", "key"),
    [
        ({"disable": ["Vsource.source", "Transformer.TR9"]}, "disable", "Transformer.TR9"),
        ({"base": {"f_hz": 60, "v_kv": 0.416}}, "base", "f_hz"),
        ({"network": "nowhere.dss"}, "network", None),
    ],
)
def test_a_composed_case_that_cannot_mean_its_network_is_named(tmp_path: Path, changes: dict[str, Any],
                                                                table: str, key: str | None) -> None:  # fmt: skip
    with pytest.raises(CaseError) as raised:
        solve_feeder(_composed(tmp_path, **changes))
    assert (raised.value.table, raised.value.key) == (table, key)


def test_an_element_named_as_one_of_the_networks_is_refused(tmp_path: Path) -> None:
    data = yaml.safe_load((CASES / "lv_island.yaml").read_text())
    clash = {"id": "LINE1", "from": "G1", "to": "1", "length_km": 0.01, "r1_ohm_per_km": 0.1, "x1_ohm_per_km": 0.1}
    with pytest.raises(CaseError, match="also an element of the network script"):
        solve_feeder(_composed(tmp_path, lines=[clash], disable=data["disable"]))


def test_a_regulator_whose_transformer_is_disabled_is_named(tmp_path: Path) -> None:
    data = {"mgflow": 1, "network": str(CASES / "opendss" / "13Bus" / "IEEE13Nodeckt.dss"),
            "disable": ["Transformer.Reg1"], "base": {"v_kv": 4.16}}  # fmt: skip
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CaseError, match=r"RegControl\.Reg1 taps a disabled transformer"):
        solve_feeder(path)


@pytest.mark.parametrize("name", ["lv_island.yaml", "lv_island_hierarchical.yaml"])
def test_a_composed_island_converts_to_one_case_that_solves_the_same(tmp_path: Path, name: str) -> None:
    """mgflow convert writes the island (network script, disabled elements, units, secondary)
    as one self-contained case: the same frequency, every node's voltage to 1e-12."""
    from mgflow.case.unbalanced_writer import write_case
    from mgflow.unbalanced.feeder import read_circuit

    circuit, _ = read_circuit(CASES / name)
    written = write_case(circuit, tmp_path / "case.yaml")
    assert "network" not in yaml.safe_load(written[0].read_text())
    original, again = solve_feeder(CASES / name).to_dict(), solve_feeder(written[0]).to_dict()
    assert again["frequency_hz"] == pytest.approx(original["frequency_hz"], rel=1e-13)
    v_original = {n["id"]: n["v_kv"] for n in original["nodes"]}
    assert {n["id"] for n in again["nodes"]} == set(v_original)
    worst = max(abs(n["v_kv"] - v_original[n["id"]]) for n in again["nodes"])
    assert worst < 1e-12 * 0.416


def test_a_case_of_a_network_script_and_units_alone_is_an_unbalanced_case(tmp_path: Path) -> None:
    """network: and dgs with no table of the unbalanced ones: read as unbalanced, not refused by the
    balanced reader's keys."""
    data = yaml.safe_load((CASES / "lv_island.yaml").read_text())
    data["network"] = str(CASES / data["network"])
    units = [dict(dg, bus="1", phases="abc") for dg in data["dgs"][:1]]
    case = {"mgflow": 1, "network": data["network"], "base": {"v_kv": 0.416}, "dgs": units}
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(case))
    result = solve_feeder(path).to_dict()  # the transformer's source kept: the unit beside a slack
    assert result["frequency_hz"] == 50.0 and result["units"][0]["id"] == "DG.DG1"


def test_the_islands_profile_runs_from_its_units() -> None:
    """No Vsource: every line conductor is on the profile, its distance from the nearest unit's
    bus (bus 1, a unit's, at 0)."""
    result = solve_feeder(CASES / "lv_island.yaml").to_dict()
    profile = result["profile"]
    lines = {row["line"] for row in profile}
    assert len(lines) == 905  # every line of the feeder
    assert min(row["distance_from_km"] for row in profile if row["bus_from"] == "1") == 0.0
