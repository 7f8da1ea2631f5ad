"""The unbalanced YAML case's ``xfmrcodes`` table (OpenDSS's XfmrCode) and ``transformers[].xfmrcode``.

Truths: a case whose transformers take their data from codes (one of them overriding the code's
keys) solves node by node to OpenDSS's solution of the same script with XfmrCode, solved by
dss-python; the same case with the code's values written out on the rows is the same circuit and
solution bit for bit, key by key (each key the row gives wins over the code's); the CSV form reads
as the YAML; ``mgflow convert`` writes the codes a script used and reads back the script's
transformers exactly; an unknown code, a code whose windings do not fit the row, and a code
lacking a key are refused naming the file, table, row and key (exit 2 from ``mgflow solve``).
"""

from __future__ import annotations

import copy
import csv
import re
from pathlib import Path
from typing import Any

import pytest
import yaml
from click.testing import CliRunner
from feeders import CASES
from unbalanced_opendss import opendss_solve

from mgflow.case import schema
from mgflow.case.unbalanced import circuit_from_data, read_unbalanced
from mgflow.case.unbalanced_writer import case_data, write_case
from mgflow.cli import main
from mgflow.dss import read_dss
from mgflow.errors import CaseError
from mgflow.phase import Transformer
from mgflow.unbalanced.build import build_network, solve_network
from mgflow.unbalanced.circuit import PhaseCircuit
from mgflow.unbalanced.dss_values import value_of
from mgflow.unbalanced.from_dss import phase_circuit

dss = pytest.importorskip("dss")

TOL_PU = 1e-6

# A 12.47 kV source feeding a Dyn bank from code c3 as it is (t1), the same code with four of its
# keys overridden (t2), and a centre-tapped single-phase service transformer from code ct
# (OpenDSS's 8500-node feeder's form: 7.2 kV to 2 x 120 V, three windings) with 120 V and 240 V
# loads. Every load is a constant impedance (OpenDSS model 2; the YAML's power load, alpha =
# beta = 2), so that no band of OpenDSS's loads enters.
SCRIPT = """clear
new circuit.x basekv=12.47 pu=1.02 angle=0 mvasc3=200 mvasc1=210
new xfmrcode.c3 phases=3 windings=2 conns=[delta wye] kvs=[12.47 0.48] kvas=[500 500] %rs=[0.6 0.7]
~ xhl=4.5 %noloadloss=0.1 %imag=0.4
new xfmrcode.ct phases=1 windings=3 kvs=[7.2 0.12 0.12] kvas=[25 25 25] %rs=[0.6 1.2 1.2] xhl=2.04 xht=2.04
~ xlt=1.36 %noloadloss=0.2 %imag=0.5
new transformer.t1 xfmrcode=c3 buses=[sourcebus lv1]
new transformer.t2 xfmrcode=c3 buses=[sourcebus lv2] xhl=6 taps=[1.025 1] kvas=[750 750] %imag=0.8
new transformer.t3 xfmrcode=ct buses=[sourcebus.2 s.1.0 s.0.2]
new load.a bus1=lv1 kv=0.48 kw=300 kvar=100 model=2
new load.b bus1=lv2.1.2 phases=1 conn=delta kv=0.48 kw=120 kvar=30 model=2
new load.c bus1=lv2 kv=0.48 kw=250 kvar=90 model=2
new load.s1 bus1=s.1 phases=1 kv=0.12 kw=8 kvar=2 model=2
new load.s2 bus1=s.2 phases=1 kv=0.12 kw=5 kvar=1 model=2
new load.s12 bus1=s.1.2 phases=1 kv=0.24 kw=10 kvar=3 model=2
set voltagebases=[12.47 0.48 0.208]
calcvoltagebases
solve
"""

C3 = {"id": "c3", "w1": {"conn": "delta", "kv": 12.47, "kva": 500, "pct_r": 0.6},
      "w2": {"conn": "wye", "kv": 0.48, "kva": 500, "pct_r": 0.7}, "xhl_pct": 4.5, "noloadloss_pct": 0.1,
      "imag_pct": 0.4}  # fmt: skip
CT = {"id": "ct", "n_phases": 1, "w1": {"kv": 7.2, "kva": 25, "pct_r": 0.6},
      "w2": {"kv": 0.12, "kva": 25, "pct_r": 1.2}, "w3": {"kv": 0.12, "kva": 25, "pct_r": 1.2},
      "xhl_pct": 2.04, "xht_pct": 2.04, "xlt_pct": 1.36, "noloadloss_pct": 0.2, "imag_pct": 0.5}  # fmt: skip


def _load(row_id: str, bus: str, kw: float, kvar: float, **more: Any) -> dict[str, Any]:
    return {"id": row_id, "bus": bus, "p_kw": kw, "q_kvar": kvar, "alpha": 2, "beta": 2, **more}


def _case() -> dict[str, Any]:
    """The script's circuit as a YAML case, by the codes."""
    return {
        "mgflow": 1, "name": "codes", "base": {"f_hz": 60, "v_bases_kv": [12.47, 0.48, 0.208]},
        "buses": [{"id": "sourcebus"}, {"id": "lv1"}, {"id": "lv2"}, {"id": "s", "phases": "ab"}],
        "sources": [{"id": "source", "bus": "sourcebus", "kind": "slack", "v_kv": 12.47, "v_pu": 1.02,
                     "mvasc3_mva": 200, "mvasc1_mva": 210}],
        "xfmrcodes": [copy.deepcopy(C3), copy.deepcopy(CT)],
        "transformers": [
            {"id": "t1", "xfmrcode": "c3", "w1": {"bus": "sourcebus"}, "w2": {"bus": "lv1"}},
            {"id": "t2", "xfmrcode": "c3", "w1": {"bus": "sourcebus", "kva": 750, "tap_pu": 1.025},
             "w2": {"bus": "lv2", "kva": 750}, "xhl_pct": 6, "imag_pct": 0.8},
            {"id": "t3", "xfmrcode": "ct", "w1": {"bus": "sourcebus", "phases": "b"}, "w2": {"bus": "s", "phases": "a"},
             "w3": {"bus": "s", "phases": "0b"}},
        ],
        "loads": [
            _load("a", "lv1", 300, 100, v_kv=0.48), _load("b", "lv2", 120, 30, phases="ab", conn="delta", v_kv=0.48),
            _load("c", "lv2", 250, 90, v_kv=0.48), _load("s1", "s", 8, 2, phases="a", v_kv=0.12),
            _load("s2", "s", 5, 1, phases="b", v_kv=0.12), _load("s12", "s", 10, 3, phases="ab", conn="delta",
                                                                 v_kv=0.24),
        ],
    }  # fmt: skip


def _written_out(data: dict[str, Any]) -> dict[str, Any]:
    """The case with each code's values (and the schema's defaults the code leaves) written on its
    rows and no xfmrcodes table: the second reading of what a code means."""
    out = copy.deepcopy(data)
    codes = {c["id"]: c for c in out.pop("xfmrcodes")}
    filled = {name: schema.XFMRCODES.filled(code) for name, code in codes.items()}
    for row in out["transformers"]:
        code = filled[row.pop("xfmrcode")]
        for key, value in code.items():
            if key == "id" or value is None or (isinstance(value, dict) and key not in codes[code["id"]]):
                continue
            if isinstance(value, dict):
                row[key] = {k: v for k, v in value.items() if v is not None} | row[key]
            else:
                row.setdefault(key, value)
    return out


def _transformers(circuit: PhaseCircuit) -> dict[str, Transformer]:
    return {b.name: b.model for b in circuit.branches if isinstance(b.model, Transformer)}


def test_a_case_by_xfmrcodes_solves_to_opendss_node_by_node(tmp_path: Path) -> None:
    script = tmp_path / "dss" / "codes.dss"
    script.parent.mkdir()
    script.write_text(SCRIPT)
    truth = opendss_solve(script, tmp_path / "run")
    assert truth.converged
    v = solve_network(build_network(circuit_from_data(_case(), "case.yaml")), 1e-12).voltages()
    assert set(v) == set(truth.voltages_v)
    worst = max(abs(v[node] - vt) / truth.base_v[node] for node, vt in truth.voltages_v.items())
    print(f"worst {worst:.2e} p.u.")
    assert worst <= TOL_PU, worst


def test_a_script_setting_values_before_its_xfmrcode_takes_the_codes_as_opendss_does(tmp_path: Path) -> None:
    """Transformer.pas's FetchXfmrCode overwrites every value, the code's defaults included: what
    a transformer set before ``XfmrCode=`` is lost (its xhl 10 becomes the code's 4.5, its %imag
    2 the code's 0.4, its xht the code's default 35), what it sets after wins."""
    lines = SCRIPT.splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("new transformer.t1"))
    lines[k] = "new transformer.t1 buses=[sourcebus lv1] xhl=10 %imag=2 xht=20 kvas=[300 300] xfmrcode=c3 %r=0.9"
    script = tmp_path / "dss" / "before.dss"
    script.parent.mkdir()
    script.write_text("\n".join(lines) + "\n")
    t1 = _transformers(phase_circuit(read_dss(script)))["Transformer.t1"]
    assert (t1.xhl_pct, t1.pct_imag, t1.xht_pct, [w.kva for w in t1.windings]) == (4.5, 0.4, 35.0, [500.0, 500.0])
    # %r after the code is winding 2's: buses=[...] left it active (the code does not move it)
    assert [w.pct_r for w in t1.windings] == [0.6, 0.9]
    truth = opendss_solve(script, tmp_path / "run")
    v = solve_network(build_network(phase_circuit(read_dss(script))), 1e-12).voltages()
    assert max(abs(v[node] - vt) / truth.base_v[node] for node, vt in truth.voltages_v.items()) <= TOL_PU


@pytest.mark.parametrize(
    "array", ["buses=[sourcebus b]", "kvs=[12.47 0.48]", "conns=[delta wye]", "kvas=[500 500]", "taps=[1 1]",
              "%rs=[0.3 0.4]", "wdg=1 kvs=[12.47 0.48]", "windings=3 kvs=[12.47 0.48 0.24]", "wdg=2 %r=0.5 wdg=1"],
)  # fmt: skip
def test_a_singular_winding_value_after_an_array_lands_where_opendss_puts_it(array: str, tmp_path: Path) -> None:
    """An array property walks every winding and leaves the last one active (Transformer.pas), so
    a %r after it is the last winding's; wdg= chooses again."""
    script = f"clear\nnew circuit.x basekv=12.47\nnew transformer.t {array} %r=0.9\n"
    engine = dss.DSS.NewContext()
    for line in script.splitlines():
        engine.Text.Command = line
    engine.Text.Command = "? transformer.t.%rs"
    theirs = [float(x) for x in engine.Text.Result.strip("[], ").split(",") if x.strip()]
    path = tmp_path / "t.dss"
    path.write_text(script)
    mine = value_of(read_dss(path).get("Transformer", "t"), "%R")
    assert isinstance(mine, tuple) and [float(x) for x in mine] == pytest.approx(theirs, abs=1e-12)


def test_a_row_by_its_code_is_the_row_with_the_codes_values_written_out_bit_for_bit() -> None:
    by_code = circuit_from_data(_case(), "case.yaml")
    written = circuit_from_data(_written_out(_case()), "case.yaml")
    assert _transformers(by_code) == _transformers(written)
    assert [b.terminals for b in by_code.branches] == [b.terminals for b in written.branches]
    v_code = solve_network(build_network(by_code), 1e-12).voltages()
    v_written = solve_network(build_network(written), 1e-12).voltages()
    assert v_code == v_written


# Each key a transformers row can take from its code, with a value other than the code's.
_OVERRIDES = [
    *((key, None, value) for key, value in (("xhl_pct", 5.5), ("xht_pct", 30.0), ("xlt_pct", 20.0),
                                            ("noloadloss_pct", 0.3), ("imag_pct", 0.9), ("ppm_antifloat", 0.0))),
    *((key, w, value) for w in ("w1", "w2") for key, value in (("kv", 0.5 if w == "w2" else 13.2), ("kva", 600),
                                                               ("pct_r", 0.9), ("tap_pu", 0.975), ("rneut_ohm", 2.0),
                                                               ("xneut_ohm", 1.5))),
    ("conn", "w1", "wye"),
]  # fmt: skip


@pytest.mark.parametrize(("key", "winding", "value"), _OVERRIDES)
def test_each_key_the_row_gives_overrides_its_codes(key: str, winding: str | None, value: float | str) -> None:
    data = _case()
    row = data["transformers"][0]
    (row[winding] if winding else row)[key] = value
    by_code = _transformers(circuit_from_data(data, "case.yaml"))
    written = _written_out(data)
    assert (written["transformers"][0][winding] if winding else written["transformers"][0])[key] == value
    assert by_code == _transformers(circuit_from_data(written, "case.yaml"))
    assert by_code["Transformer.t1"] != _transformers(circuit_from_data(_case(), "case.yaml"))["Transformer.t1"]


def _refused(data: dict[str, Any]) -> CaseError:
    with pytest.raises(CaseError) as err:
        circuit_from_data(data, "case.yaml")
    return err.value


def _edit(path: tuple[Any, ...], value: Any, table: str = "transformers") -> dict[str, Any]:
    """The case with one value set (``path`` into a row of ``table``; None deletes it)."""
    data = _case()
    *inner, last = path
    target = data[table]
    for step in inner:
        target = target[step]
    if value is None:
        del target[last]
    else:
        target[last] = value
    return data


@pytest.mark.parametrize(
    ("data", "where", "words"),
    [
        (_edit((0, "xfmrcode"), "c9"), ("transformers", "t1", "xfmrcode"), "xfmrcode 'c9' is not in xfmrcodes"),
        (_edit((2, "w3"), None), ("transformers", "t3", "w3"), "xfmrcode 'ct' has 3 windings, the row gives 2"),
        (_edit((0, "w3"), {"bus": "lv1"}), ("transformers", "t1", "w3"), "xfmrcode 'c3' has 2 windings"),
        (_edit((2, "w1", "phases"), "abc"), ("transformers", "t3", "w1.phases"), "(n_phases 1 from xfmrcode 'ct')"),
        (_edit((2, "n_phases"), 3), ("transformers", "t3", "w1.phases"), "a winding of 3 phase"),
        (_edit((0, "w1", "kv"), None, "xfmrcodes"), ("xfmrcodes", "c3", "w1.kv"), "required key missing"),
        (_edit((1, "n_phases"), 4, "xfmrcodes"), ("xfmrcodes", "ct", "n_phases"), "1, 2 or 3"),
        (_edit((0, "w1", "bus"), "x"), ("transformers", "t1", "w1.bus"), "bus 'x' is not in buses"),
    ],
)  # fmt: skip
def test_a_code_that_does_not_fit_is_refused_naming_file_table_row_and_key(
    data: dict[str, Any], where: tuple[str, str, str], words: str
) -> None:
    error = _refused(data)
    assert (error.file, error.table, error.row, error.key) == ("case.yaml", *where)
    assert words in error.message


def test_a_row_without_a_code_still_needs_each_windings_kv() -> None:
    data = _written_out(_case())
    del data["transformers"][1]["w2"]["kv"]
    error = _refused(data)
    assert (error.table, error.row, error.key) == ("transformers", "t2", "w2.kv")
    assert error.message.startswith("required key missing (rated voltage")


def test_a_bad_code_exits_2_from_mgflow_solve(tmp_path: Path) -> None:
    case = tmp_path / "case.yaml"
    case.write_text(yaml.safe_dump(_edit((0, "xfmrcode"), "c9")))
    run = CliRunner().invoke(main, ["solve", str(case)])
    assert run.exit_code == 2 and "transformers[t1].xfmrcode" in run.output


def _flat(row: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in row.items():
        if isinstance(value, dict):
            out |= {f"{key}.{inner}": v for inner, v in value.items()}
        else:
            out[key] = value
    return out


def _csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """The rows as a CSV table written by hand (nested keys as w1.kv columns, absent cells empty)."""
    flat = [_flat(row) for row in rows]
    columns = list(dict.fromkeys(c for row in flat for c in row))
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        writer.writerows([[row.get(c, "") for c in columns] for row in flat])


def test_the_csv_form_reads_as_the_yaml(tmp_path: Path) -> None:
    data = _case()
    _csv(tmp_path / "codes.csv", data["xfmrcodes"])
    _csv(tmp_path / "xfmrs.csv", data["transformers"])
    case = tmp_path / "case.yaml"
    case.write_text(yaml.safe_dump({**data, "xfmrcodes": "codes.csv", "transformers": "xfmrs.csv"}))
    assert _transformers(read_unbalanced(case)) == _transformers(circuit_from_data(data, "case.yaml"))


def test_convert_writes_the_scripts_xfmrcodes_and_reads_back_its_transformers(tmp_path: Path) -> None:
    script = tmp_path / "codes.dss"
    script.write_text(SCRIPT)
    dss = phase_circuit(read_dss(script))
    data = case_data(dss)
    assert [code["id"] for code in data["xfmrcodes"]] == ["c3", "ct"]
    rows = {row["id"]: row for row in data["transformers"]}
    assert {row_id: row.get("xfmrcode") for row_id, row in rows.items()} == {"t1": "c3", "t2": "c3", "t3": "ct"}
    # t2 gives what it set after its code, and nothing else
    assert rows["t2"]["xhl_pct"] == 6.0 and rows["t2"]["imag_pct"] == 0.8 and rows["t2"]["w1"]["tap_pu"] == 1.025
    assert "noloadloss_pct" not in rows["t2"] and "kv" not in rows["t2"]["w1"]
    written = write_case(dss, tmp_path / "out" / "case.yaml", csv_rows=1)
    assert {p.name for p in written} >= {"case.xfmrcodes.csv", "case.transformers.csv"}
    back = read_unbalanced(written[0])
    assert _transformers(back) == _transformers(dss)
    assert {b.name: b.xfmrcode.name for b in back.branches if b.xfmrcode} == {
        "Transformer.t1": "c3", "Transformer.t2": "c3", "Transformer.t3": "ct"
    }  # fmt: skip
    v_dss = solve_network(build_network(dss), 1e-12).voltages()
    v_back = solve_network(build_network(back), 1e-12).voltages()
    assert max(abs(v_dss[n] - v_back[n]) for n in v_dss) <= 1e-9 * max(abs(x) for x in v_dss.values())


def test_a_case_read_back_writes_its_codes_again() -> None:
    data = case_data(circuit_from_data(_case(), "case.yaml"))
    assert [code["id"] for code in data["xfmrcodes"]] == ["c3", "ct"]
    assert [row["xfmrcode"] for row in data["transformers"]] == ["c3", "c3", "ct"]


def test_the_8500_node_feeder_converts_with_its_xfmrcodes() -> None:
    """IEEE 8500's service transformers name XfmrCodes (LoadXfmrCodes.dss): the converted case
    holds each code used and names it on each such row, found in the script's text."""
    folder = CASES / "8500-Node"
    text = (folder / "LoadXfmrCodes.dss").read_text(encoding="latin-1")
    named = dict(re.findall(r"(?im)^new\s+transformer\.(\S+)\s+xfmrcode=(\S+)", text))
    data = case_data(phase_circuit(read_dss(folder / "Master.dss")))
    rows = {row["id"].lower(): row for row in data["transformers"]}
    assert {name: rows[name.lower()].get("xfmrcode") for name in named} == named
    assert sorted(code["id"] for code in data["xfmrcodes"]) == sorted(set(named.values()))
