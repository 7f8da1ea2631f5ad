"""``lines[].switch``: a closed switch in the unbalanced YAML case, OpenDSS's ``switch=yes``.

Truth: the YAML case with switches equals the OpenDSS script with ``switch=yes`` lines solved by
OpenDSS (dss-python), node by node; ``mgflow convert`` writes such lines as ``switch: true`` (not
their expanded matrices) and the case it writes solves to the script's answer. A switch takes no
impedance or length key: each one given is refused by name, as is a line without a length.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
import yaml
from feeders import CASES
from unbalanced_opendss import opendss_solve

from mgflow.case.unbalanced import circuit_from_data, read_unbalanced
from mgflow.case.unbalanced_writer import case_data, write_case
from mgflow.dss import read_dss
from mgflow.errors import CaseError
from mgflow.unbalanced.build import build_network, solve_network
from mgflow.unbalanced.circuit import PhaseCircuit
from mgflow.unbalanced.from_dss import phase_circuit

TOL_PU = 1e-6
# a line's sequence data (ohm, nF per km) and the loads behind the switches (kW, kvar)
LINE = {"r1_ohm_per_km": 0.19, "x1_ohm_per_km": 0.41, "r0_ohm_per_km": 0.52, "x0_ohm_per_km": 1.3,
        "c1_nf_per_km": 11.0, "c0_nf_per_km": 5.0}  # fmt: skip
SCRIPT = """clear
new circuit.sw basekv=12.47 pu=1.01 mvasc3=200 mvasc1=210
new line.feeder bus1=sourcebus bus2=b2 length=3 r1=0.19 x1=0.41 r0=0.52 x0=1.3 c1=11 c0=5
new line.sw3 bus1=b2 bus2=b3 switch=yes
new line.sw1 bus1=b3.2 bus2=b4.2 phases=1 switch=yes
new line.tail bus1=b4.2 bus2=b5.2 phases=1 length=0.5 r1=0.19 x1=0.41 c1=11
new load.l3 bus1=b3 kv=12.47 kw=900 kvar=300 model=1 vminpu=0.5 vmaxpu=1.5
new load.l5 bus1=b5.2 phases=1 kv=7.2 kw=150 kvar=40 model=1 vminpu=0.5 vmaxpu=1.5
set voltagebases=[12.47]
calcvoltagebases
solve
"""


def _yaml_case() -> dict[str, Any]:
    """SCRIPT as a YAML case: the switches by ``switch: true`` alone."""
    return {
        "mgflow": 1,
        "name": "switches",
        "base": {"f_hz": 60, "v_kv": 12.47, "v_bases_kv": [12.47]},
        "buses": [{"id": b} for b in ("sourcebus", "b2", "b3")] + [{"id": b, "phases": "b"} for b in ("b4", "b5")],
        "sources": [{"id": "sw", "bus": "sourcebus", "kind": "slack", "v_pu": 1.01, "mvasc3_mva": 200,
                     "mvasc1_mva": 210}],
        "lines": [
            {"id": "feeder", "from": "sourcebus", "to": "b2", "length_km": 3, **LINE},
            {"id": "sw3", "from": "b2", "to": "b3", "switch": "true"},
            {"id": "sw1", "from": "b3", "to": "b4", "phases": "b", "switch": True},
            {"id": "tail", "from": "b4", "to": "b5", "phases": "b", "length_km": 0.5, "r1_ohm_per_km": 0.19,
             "x1_ohm_per_km": 0.41, "c1_nf_per_km": 11},
        ],
        "loads": [
            {"id": "l3", "bus": "b3", "p_kw": 900, "q_kvar": 300},
            {"id": "l5", "bus": "b5", "phases": "b", "v_kv": 7.2, "p_kw": 150, "q_kvar": 40},
        ],
    }  # fmt: skip


def _voltages(circuit: PhaseCircuit) -> dict[str, complex]:
    return solve_network(build_network(circuit), 1e-12).voltages()


def _script(tmp_path: Path) -> Path:
    path = tmp_path / "switches.dss"
    path.write_text(SCRIPT)
    return path


def test_yaml_switches_equal_opendss_switches_node_by_node(tmp_path: Path) -> None:
    truth = opendss_solve(_script(tmp_path), tmp_path / "run")
    assert truth.converged
    v = _voltages(circuit_from_data(_yaml_case(), "<test>"))
    assert set(v) == set(truth.voltages_v)
    diff = {k: abs(v[k] - vt) / truth.base_v[k] for k, vt in truth.voltages_v.items()}
    worst = max(diff, key=diff.__getitem__)
    assert diff[worst] <= TOL_PU, f"node {worst} differs by {diff[worst]:.3e} p.u."
    # the switches' drop is OpenDSS's stub, not nothing: the buses either side differ
    assert abs(v["b2.1"] - v["b3.1"]) > 1e-3


def test_converted_switches_are_written_as_switches_and_solve_to_the_script(tmp_path: Path) -> None:
    script = _script(tmp_path)
    dss = phase_circuit(read_dss(script))
    written = write_case(dss, tmp_path / "case.yaml")
    rows = {row["id"]: row for row in yaml.safe_load(written[0].read_text())["lines"]}
    assert rows["sw3"] == {"id": "sw3", "from": "b2", "to": "b3", "phases": "abc", "switch": True}
    assert rows["sw1"] == {"id": "sw1", "from": "b3", "to": "b4", "phases": "b", "switch": True}
    assert all("switch" not in rows[k] for k in ("feeder", "tail"))
    yml = read_unbalanced(written[0])
    lengths = {b.name: b.length_km for b in yml.branches}
    assert lengths["Line.sw3"] == lengths["Line.sw1"] == 0.0, "a switch has no length along the feeder"
    v_yml, v_dss = _voltages(yml), _voltages(dss)
    truth = opendss_solve(script, tmp_path / "run")
    assert set(v_yml) == set(v_dss) == set(truth.voltages_v)
    assert max(abs(v_yml[k] - v_dss[k]) / truth.base_v[k] for k in v_dss) <= 1e-10
    assert max(abs(v_yml[k] - truth.voltages_v[k]) / truth.base_v[k] for k in v_dss) <= TOL_PU


@pytest.mark.parametrize(
    ("feeder", "names"),
    [("13Bus/IEEE13Nodeckt.dss", ["671692"]), ("123Bus/IEEE123Master.dss", [f"Sw{k}" for k in range(1, 9)])],
)
def test_feeder_switches_with_their_own_impedance_keep_it(feeder: str, names: list[str]) -> None:
    """IEEE 13's switch (``switch=y`` then r1=1e-4 ...: OpenDSS takes the impedance written last)
    and IEEE 123's (short lines of r1=1e-3, not ``switch=yes``) are not OpenDSS's switch stub:
    converted, they keep their own data (a linecode), never ``switch: true``."""
    rows = {row["id"]: row for row in case_data(phase_circuit(read_dss(CASES / feeder)))["lines"]}
    for name in names:
        assert "switch" not in rows[name] and "linecode" in rows[name], name


def test_the_8500_node_feeder_s_switches_are_written_as_switches() -> None:
    """Its switches (``switch=y`` then the stub's own R1=1 1 1 1, Length=0.001): every enabled one
    written as ``switch: true`` (test_unbalanced_yaml's round trip solves the case it makes)."""
    dss = read_dss(CASES / "8500-Node" / "Master.dss")
    switches = {o.name.lower() for o in dss.of_class("Line") if o.props.get("Switch") is True and o.enabled}
    rows = case_data(phase_circuit(dss))["lines"]
    assert len(switches) > 30
    assert {str(row["id"]).lower() for row in rows if row.get("switch") is True} == switches


_SWITCH_DATA = {"length_km": 0.001, "linecode": "lc", "geometry": "g", "earth_model": "carson",
                "r1_ohm_per_km": 1, "x_matrix_ohm_per_km": [1, 0, 1], "c0_nf_per_km": 1, "rg_ohm_per_km": 0.05,
                "rho_ohm_m": 100}  # fmt: skip


@pytest.mark.parametrize(("key", "value"), _SWITCH_DATA.items())
def test_a_switch_given_impedance_or_length_is_named(key: str, value: Any) -> None:
    data = _yaml_case()
    data["lines"][1][key] = value
    message = f"a switch has OpenDSS's switch impedance and no length: {key} is not a switch's key"
    with pytest.raises(CaseError, match=re.escape(message)) as err:
        circuit_from_data(data, "case.yaml")
    assert (err.value.file, err.value.table, err.value.row, err.value.key) == ("case.yaml", "lines", "sw3", key)


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        ({"switch": "maybe"}, "switch", "expected true or false, got str 'maybe'"),
        ({"switch": "false"}, "length_km", "required key missing (length; only a switch has none)"),
        ({"switch": 1}, "switch", "expected true or false, got int 1"),
    ],
)
def test_a_bad_switch_value_or_a_line_without_length_is_named(change: dict[str, Any], key: str, words: str) -> None:
    data = _yaml_case()
    data["lines"][1].update(change)
    with pytest.raises(CaseError, match=re.escape(words)) as err:
        circuit_from_data(data, "case.yaml")
    assert (err.value.table, err.value.row, err.value.key) == ("lines", "sw3", key)


def test_switch_true_false_in_any_spelling_or_a_csv_cell(tmp_path: Path) -> None:
    """``switch`` as YAML text (true, True, TRUE), a Python bool or a CSV cell is one value: the
    same circuit, solved to the same voltages bit for bit."""
    base = _voltages(circuit_from_data(_yaml_case(), "<test>"))
    data = _yaml_case()
    data["lines"][1]["switch"], data["lines"][2]["switch"] = "True", "TRUE"
    assert _voltages(circuit_from_data(data, "<test>")) == base
    columns = ["id", "from", "to", "phases", "switch", "length_km", *LINE]
    rows = [["feeder", "sourcebus", "b2", "", "FALSE", "3", *map(str, LINE.values())],
            ["sw3", "b2", "b3", "", "true", *[""] * 7], ["sw1", "b3", "b4", "b", "True", *[""] * 7],
            ["tail", "b4", "b5", "b", "", "0.5", "0.19", "0.41", "", "", "11", ""]]  # fmt: skip
    (tmp_path / "lines.csv").write_text("\n".join(",".join(r) for r in [columns, *rows]) + "\n")
    (tmp_path / "case.yaml").write_text(yaml.safe_dump(_yaml_case() | {"lines": "lines.csv"}))
    assert _voltages(read_unbalanced(tmp_path / "case.yaml")) == base
