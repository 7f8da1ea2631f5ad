"""Unbalanced YAML cases (``mgflow.case.unbalanced``) and ``mgflow convert FEEDER.dss --to
case.yaml`` (``mgflow.case.unbalanced_writer``).

The round trip: every shipped feeder converts, and the YAML case read back is the .dss's circuit
element by element (each branch's Yprim, each load unit, each regulator) and solves to its answer
(same nodes, bases and taps); an element the case cannot hold is refused by name. Closed forms for
the YAML-only keys: a two-bus line by sequence data against the symmetrical-component solution, a
single-phase load behind a delta-wye transformer (no zero sequence on the delta side, ampere-turn
balance), per-phase loads and units drawing or injecting what was asked at the solved voltages
(measured by Kirchhoff's law on the network).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from conftest import ROOT
from feeders import CASES, FEEDERS
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.case.reader import load_case
from mgflow.case.unbalanced import LOAD_MODELS, circuit_from_data, read_unbalanced
from mgflow.case.unbalanced_writer import case_data, write_case
from mgflow.case.yamlfile import parse_yaml
from mgflow.cli import main
from mgflow.dss import read_dss
from mgflow.errors import CaseError
from mgflow.phase import Vsource
from mgflow.unbalanced.build import GROUND, NetworkSolution, branch_stamp
from mgflow.unbalanced.circuit import Branch, Injection, PhaseCircuit, Piece, Terminal
from mgflow.unbalanced.dss_loads import GENERATOR_PQ
from mgflow.unbalanced.from_dss import phase_circuit
from mgflow.unbalanced.network import Nodes
from mgflow.unbalanced.regcontrol import RegulatedSolution, solve_regulated

CONVERTED = FEEDERS
LARGE = "8500-Node/Master.dss"  # its own voltage test: its switches leave floating nodes
# A reactor by its sequence impedances (a ReactorMatrix) has no YAML keys yet: refused by name.
UNWRITABLE = """Clear
New Circuit.t basekv=12.47 phases=3
New Reactor.rm bus1=sourcebus bus2=b2 phases=3 Z1=[1 2] Z0=[3 4]
New Load.l bus1=b2 kv=12.47 kw=100
Solve
"""
# The .dss path itself is reproducible only to the round-off its stiff sources leave (Newton
# stops at 8 ulps of the largest |Y||V|, 2e-8 p.u. of current on the IEEE 13-node feeder): the
# same circuit with its elements stamped in another order moves IEEE 13's nodes by 1.6e-9 p.u.,
# and the per-km rescaling of per-mile data changes Yprim at 4e-16. The circuit itself is
# compared to 1e-13 (test_converted_feeder_is_the_same_circuit); its voltages to this.
V_TOL_PU = 1e-7
Y_TOL = 1e-13


def _write(feeder: str, into: Path) -> tuple[PhaseCircuit, PhaseCircuit, list[Path]]:
    circuit = phase_circuit(read_dss(CASES / feeder))
    written = write_case(circuit, into / "case.yaml")
    return circuit, read_unbalanced(written[0]), written


@pytest.mark.parametrize("feeder", [*CONVERTED, LARGE])
def test_converted_feeder_is_the_same_circuit(feeder: str, tmp_path: Path) -> None:
    dss, yml, written = _write(feeder, tmp_path)
    assert all(p.parent == tmp_path for p in written), "the case is self-contained"
    by_name = {b.name.lower(): b for b in yml.branches}
    assert sorted(by_name) == sorted(b.name.lower() for b in dss.branches)
    f = dss.base_frequency_hz
    for b in dss.branches:
        other = by_name[b.name.lower()]
        assert other.terminals == b.terminals, b.name
        y_dss, y_yml = branch_stamp(b, Nodes(), f).yprim_s, branch_stamp(other, Nodes(), f).yprim_s
        assert np.max(np.abs(y_dss - y_yml)) <= Y_TOL * np.max(np.abs(y_dss)), b.name
    injections = {i.name.lower(): i for i in yml.injections}
    for inj in dss.injections:
        other = injections[inj.name.lower()]
        assert other.kind is inj.kind and other.parameters == inj.parameters, inj.name
        assert other.v_base_v == pytest.approx(inj.v_base_v, rel=Y_TOL), inj.name
        for mine, theirs in zip(other.pieces, inj.pieces, strict=True):
            assert (mine.node_from, mine.node_to) == (theirs.node_from, theirs.node_to), inj.name
            assert complex(mine.p_w, mine.q_var) == pytest.approx(complex(theirs.p_w, theirs.q_var), rel=Y_TOL)
    assert yml.regulators == dss.regulators
    assert yml.voltage_bases_kv == dss.voltage_bases_kv and yml.base_frequency_hz == f


def _voltages_pu(sol: NetworkSolution) -> dict[str, complex]:
    base = sol.network.v_base_v
    return {name: v / base[k] for k, (name, v) in enumerate(sol.voltages().items())}


@pytest.mark.parametrize("feeder", CONVERTED)
def test_converted_feeder_solves_to_the_dss_answer(feeder: str, tmp_path: Path) -> None:
    dss, yml, _ = _write(feeder, tmp_path)
    mine, theirs = solve_regulated(yml), solve_regulated(dss)
    assert dict(mine.taps) == dict(theirs.taps), "the regulators settle on the same taps"
    v_mine, v_theirs = _voltages_pu(mine.solution), _voltages_pu(theirs.solution)
    assert set(v_mine) == set(v_theirs)
    bases = dict(zip(mine.solution.network.nodes.names, mine.solution.network.v_base_v, strict=True))
    bases_dss = dict(zip(theirs.solution.network.nodes.names, theirs.solution.network.v_base_v, strict=True))
    assert bases == pytest.approx(bases_dss, rel=1e-12)
    worst = max(v_mine, key=lambda n: abs(v_mine[n] - v_theirs[n]))
    assert abs(v_mine[worst] - v_theirs[worst]) <= V_TOL_PU, worst


def test_an_element_the_case_cannot_hold_is_refused_by_name(tmp_path: Path) -> None:
    script = tmp_path / "reactor.dss"
    script.write_text(UNWRITABLE)
    with pytest.raises(CaseError, match=r"Reactor\.rm: a ReactorMatrix element; it cannot be written") as err:
        write_case(phase_circuit(read_dss(script)), tmp_path / "case.yaml")
    assert (err.value.table, err.value.key) == ("reactors", "model")
    assert not (tmp_path / "case.yaml").exists(), "nothing is written"
    run = CliRunner().invoke(main, ["convert", str(script), "--to", str(tmp_path / "case.yaml")])
    assert run.exit_code == 2 and "Reactor.rm" in run.output


def test_8500_node_feeder_solves_to_the_dss_answer(tmp_path: Path) -> None:
    """The 8500-node feeder (split-phase secondaries: windings from the earth to a phase, 0b;
    switches on bus.2): the same taps, and every node within V_TOL_PU of the .dss path's but the
    switches' floating third conductors (joined by the switch's capacitance alone), which round-off
    alone moves by ~1e-4 p.u. (test_unbalanced_feeders' bound): held to that sensitivity."""
    feeders = pytest.importorskip("test_unbalanced_feeders")
    dss, yml, _ = _write(LARGE, tmp_path)
    mine, theirs = solve_regulated(yml), solve_regulated(dss)
    assert dict(mine.taps) == dict(theirs.taps)
    v_mine, v_theirs = _voltages_pu(mine.solution), _voltages_pu(theirs.solution)
    names = theirs.solution.network.nodes.names
    sensitivity = dict(zip(names, feeders._round_off_sensitivity_pu(theirs.solution), strict=True))
    diff = {n: abs(v_mine[n] - v_theirs[n]) for n in names}
    well = {n: d for n, d in diff.items() if sensitivity[n] <= 1e-2 * V_TOL_PU}
    assert max(well.values()) <= V_TOL_PU and len(well) > 0.99 * len(diff)
    assert all(diff[n] <= sensitivity[n] for n in set(diff) - set(well))


def test_convert_command_writes_a_case_that_mgflow_solve_solves(tmp_path: Path) -> None:
    feeder = CASES / "13Bus" / "IEEE13Nodeckt.dss"
    target = tmp_path / "ieee13" / "case.yaml"
    run = CliRunner().invoke(main, ["convert", str(feeder), "--to", str(target)])
    assert run.exit_code == 0, run.output
    again = CliRunner().invoke(main, ["convert", str(feeder), "--to", str(target)])
    assert again.exit_code == 2 and "--force" in again.output
    solved = CliRunner().invoke(main, ["solve", str(target), "--json"])
    assert solved.exit_code == 0, solved.output


# --- closed forms -------------------------------------------------------------------------------

A = np.exp(2j * np.pi / 3)
E_LL_KV = 12.47


def _case(**tables: Any) -> dict[str, Any]:
    return {"mgflow": 1, "name": "closed form", "base": {"f_hz": 60, "v_kv": E_LL_KV}, **tables}


def _solve(data: dict[str, Any]) -> RegulatedSolution:
    return solve_regulated(circuit_from_data(data, "<test>"))


def test_two_bus_line_by_sequence_data_equals_the_symmetrical_component_solution() -> None:
    """A single-phase constant-impedance load at the end of a line by sequence data, fed by a
    source of given Z1, Z0: the three sequence networks in series with 3 Z_load."""
    zs1, zs0 = complex(0.5, 3.0), complex(1.5, 9.0)
    zl1_km, zl0_km, length_km = complex(0.19, 0.40), complex(0.59, 1.33), 2.5
    p_w, q_var, v_unit_v = 500e3, 200e3, 7200.0
    data = _case(
        buses=[{"id": "s"}, {"id": "r"}],
        sources=[{"id": "grid", "bus": "s", "kind": "slack", "r1_ohm": zs1.real, "x1_ohm": zs1.imag,
                  "r0_ohm": zs0.real, "x0_ohm": zs0.imag}],
        lines=[{"id": "l1", "from": "s", "to": "r", "length_km": length_km, "r1_ohm_per_km": zl1_km.real,
                "x1_ohm_per_km": zl1_km.imag, "r0_ohm_per_km": zl0_km.real, "x0_ohm_per_km": zl0_km.imag}],
        loads=[{"id": "ld", "bus": "r", "phases": "a", "v_kv": v_unit_v / 1e3, "p_kw": p_w / 1e3,
                "q_kvar": q_var / 1e3, "alpha": 2, "beta": 2}],
    )  # fmt: skip
    v = _solve(data).solution.voltages()
    e = E_LL_KV * 1e3 / math.sqrt(3.0)
    z1, z0 = zs1 + zl1_km * length_km, zs0 + zl0_km * length_km
    z_load = v_unit_v**2 / complex(p_w, -q_var)
    i0 = e / (2.0 * z1 + z0 + 3.0 * z_load)
    v0, v1, v2 = -z0 * i0, e - z1 * i0, -z1 * i0
    expected = {"r.1": v0 + v1 + v2, "r.2": v0 + A**2 * v1 + A * v2, "r.3": v0 + A * v1 + A**2 * v2}
    for node, want in expected.items():
        assert abs(v[node] - want) <= 1e-9 * e, node


def test_single_phase_load_behind_delta_wye_blocks_the_zero_sequence() -> None:
    """A Dyn transformer feeding one phase-to-earth load: on the delta side no zero-sequence
    current, and the two line currents of the loaded winding carry the load's current by the
    turns ratio (ampere-turn balance: no magnetising or anti-float shunt)."""
    kv_hv, kv_lv = 12.47, 0.416
    data = _case(
        buses=[{"id": "hv"}, {"id": "lv"}],
        sources=[{"id": "grid", "bus": "hv", "kind": "slack", "mvasc3_mva": 500, "mvasc1_mva": 400}],
        transformers=[{"id": "t1", "w1": {"bus": "hv", "conn": "delta", "kv": kv_hv, "kva": 500},
                       "w2": {"bus": "lv", "conn": "wye", "kv": kv_lv, "kva": 500}, "xhl_pct": 4,
                       "ppm_antifloat": 0}],
        loads=[{"id": "ld", "bus": "lv", "phases": "a", "v_kv": kv_lv / math.sqrt(3), "p_kw": 60, "q_kvar": 20}],
    )  # fmt: skip
    sol = _solve(data).solution
    net, v = sol.network, sol.solution.v
    k = next(i for i, b in enumerate(net.circuit.branches) if b.name == "Transformer.t1")
    stamp = net.stamps[k]
    nodes = np.asarray(stamp.nodes)
    v_cond = np.where(nodes == GROUND, 0.0, v[np.maximum(nodes, 0)])
    i_cond = stamp.yprim_s @ v_cond
    i_hv, i_lv = i_cond[:3], i_cond[4:7]
    assert abs(i_hv.sum()) <= 1e-12 * np.max(np.abs(i_hv)), "no zero sequence on the delta side"
    assert np.max(np.abs(i_lv[1:])) <= 1e-9 * abs(i_lv[0]), "only phase a is loaded"
    ratio = (kv_lv / math.sqrt(3.0)) / kv_hv
    loaded = np.sort(np.abs(i_hv))
    assert loaded[0] <= 1e-9 * loaded[2], "the delta's third line carries nothing"
    assert loaded[1:] == pytest.approx([abs(i_lv[0]) * ratio] * 2, rel=1e-12)


def test_per_phase_loads_draw_what_was_asked_at_the_solved_voltages() -> None:
    """The shipped example's loads: each unit's power, from the network's own currents at its
    node (Kirchhoff: what the elements do not take there, the load does), equals its per-phase
    p_kw, q_kvar under its law at the solved voltage."""
    case = ROOT / "cases" / "unbalanced_4bus.yaml"
    data = yaml.safe_load(case.read_text())
    sol = solve_regulated(read_unbalanced(case)).solution
    net, v = sol.network, sol.solution.v
    drawn = -(net.equations.y @ v)  # the current the loads take out of each node
    index = net.nodes.index
    rows = {row["id"]: row for row in data["loads"]}
    four = rows["load4"]
    for phase, k in (("a", 1), ("b", 2), ("c", 3)):
        node, neutral = index[f"n4.{k}"], index["n4.4"]
        s = (v[node] - v[neutral]) * np.conj(drawn[node])
        want = complex(four["p_kw"][phase], four["q_kvar"][phase]) * 1e3  # constant power
        assert s == pytest.approx(want, rel=1e-9), phase
    lamp = rows["lamp"]
    node = index["n3.2"]
    # n3.2 also feeds the line and the transformer: the lamp's current is the rest at that node
    v_pu = abs(v[node]) / (lamp["v_kv"] * 1e3)
    s = v[node] * np.conj(drawn[node])
    assert s == pytest.approx(complex(lamp["p_kw"], lamp["q_kvar"]) * 1e3 * v_pu, rel=1e-9)


# --- errors -------------------------------------------------------------------------------------


def _small(**changes: Any) -> dict[str, Any]:
    data = _case(
        buses=[{"id": "s"}, {"id": "r", "phases": "ab"}],
        sources=[{"id": "grid", "bus": "s", "kind": "slack"}],
        lines=[{"id": "l1", "from": "s", "to": "r", "phases": "ab", "length_km": 1, "r1_ohm_per_km": 0.2,
                "x1_ohm_per_km": 0.4}],
        loads=[{"id": "ld", "bus": "r", "phases": "ab", "conn": "delta", "p_kw": 10}],
    )  # fmt: skip
    for table, row in changes.items():
        data.setdefault(table, []).append(row)
    return data


@pytest.mark.parametrize(
    ("table", "row", "row_id", "key", "words"),
    [
        ("transformers", {"id": "t", "w1": {"bus": "s", "kv": 12.47}, "w2": {"bus": "r", "conn": "delta", "kv": 0.4}},
         "t", "w2.phases", "a winding of 3 phase"),
        ("transformers", {"id": "t", "w1": {"bus": "s", "kv": 12.47},
                          "w2": {"bus": "s", "conn": "delta", "phases": "aab", "kv": 0.4}},
         "t", "w2.phases", "a delta winding needs three distinct phases"),
        ("loads", {"id": "x", "bus": "r", "phases": "c", "p_kw": 1}, "x", "phases", "not one of bus 'r''s phases"),
        ("loads", {"id": "x", "bus": "s", "p_kw": {"a": 1, "d": 2}}, "x", "p_kw", "not a unit of this element"),
        ("loads", {"id": "x", "bus": "s", "model": "current", "p_kw": 1, "alpha": 2}, "x", "alpha",
         "model current does not take alpha"),
        ("lines", {"id": "l2", "from": "s", "to": "r", "phases": "ab", "length_km": 1, "linecode": "lc",
                   "r1_ohm_per_km": 1}, "l2", "r1_ohm_per_km", "a linecode or the line's own data"),
        ("lines", {"id": "l2", "from": "s", "to": "r", "phases": "ab", "length_km": 1,
                   "r_matrix_ohm_per_km": [1, 2, 3, 4, 5], "x_matrix_ohm_per_km": [1, 0, 1]},
         "l2", "r_matrix_ohm_per_km", "needs 3 or 4 values"),
        ("capacitors", {"id": "c", "bus": "s", "conn": "delta", "phases": "a", "kvar": 10}, "c", "phases",
         "a delta element spans"),
    ],
)  # fmt: skip
def test_errors_name_table_row_and_key(table: str, row: dict[str, Any], row_id: str, key: str, words: str) -> None:
    data = _small(**{table: row})
    data["linecodes"] = [{"id": "lc", "r1_ohm_per_km": 1, "x1_ohm_per_km": 1}]
    with pytest.raises(CaseError, match=words) as err:
        circuit_from_data(data, "case.yaml")
    assert (err.value.file, err.value.table, err.value.row, err.value.key) == ("case.yaml", table, row_id, key)


def test_bad_unbalanced_case_exits_2_from_mgflow_solve(tmp_path: Path) -> None:
    data = _small(loads={"id": "x", "bus": "r", "phases": "c", "p_kw": 1})
    case = tmp_path / "case.yaml"
    case.write_text(yaml.safe_dump(data))
    run = CliRunner().invoke(main, ["solve", str(case)])
    assert run.exit_code == 2 and "loads[x].phases" in run.output


def test_balanced_studies_refuse_an_unbalanced_case_naming_its_key(tmp_path: Path) -> None:
    case = tmp_path / "case.yaml"
    case.write_text(yaml.safe_dump(_small()))
    with pytest.raises(CaseError, match="an unbalanced case") as err:
        load_case(case)
    assert err.value.key == "buses[].phases"


def test_shipped_unbalanced_example_solves() -> None:
    run = CliRunner().invoke(main, ["solve", str(ROOT / "cases" / "unbalanced_4bus.yaml"), "--json"])
    assert run.exit_code == 0, run.output


def test_grid_feeding_unit_injects_its_per_phase_powers() -> None:
    """A pq source (constant P, Q at every voltage) injects exactly its per-phase p_kw, q_kvar:
    measured by Kirchhoff's law at its nodes, where nothing else draws."""
    asked = {"a": (30.0, 5.0), "b": (10.0, -4.0), "c": (0.0, 8.0)}
    data = _case(
        buses=[{"id": "s"}, {"id": "r"}],
        sources=[{"id": "grid", "bus": "s", "kind": "slack"},
                 {"id": "pv", "bus": "r", "kind": "pq", "p_kw": {k: p for k, (p, _) in asked.items()},
                  "q_kvar": {k: q for k, (_, q) in asked.items()}}],
        lines=[{"id": "l1", "from": "s", "to": "r", "length_km": 3, "r1_ohm_per_km": 0.3, "x1_ohm_per_km": 0.4}],
    )  # fmt: skip
    sol = _solve(data).solution
    v = sol.solution.v
    drawn = -(sol.network.equations.y @ v)
    for phase, k in (("a", 1), ("b", 2), ("c", 3)):
        node = sol.network.nodes.index[f"r.{k}"]
        injected = -v[node] * np.conj(drawn[node])
        assert injected == pytest.approx(complex(*asked[phase]) * 1e3, rel=1e-9, abs=1e-6), phase


def test_csv_tables_with_per_phase_columns_read_as_their_yaml(tmp_path: Path) -> None:
    """loads as a CSV file with p_kw.a ... columns (and a delta load's p_kw.ab) is the same
    circuit as the inline table."""
    loads = [
        {"id": "w", "bus": "s", "p_kw": {"a": 10, "c": 3}, "q_kvar": 2},
        {"id": "d", "bus": "s", "conn": "delta", "p_kw": {"ab": 4, "bc": 5}, "q_kvar": {"bc": 1}},
    ]
    inline = _case(buses=[{"id": "s"}], sources=[{"id": "grid", "bus": "s", "kind": "slack"}], loads=loads)
    (tmp_path / "loads.csv").write_text("id,bus,conn,p_kw.a,p_kw.c,p_kw.ab,p_kw.bc,q_kvar,q_kvar.bc\n"
                                        "w,s,,10,3,,,2,\nd,s,delta,,,4,5,,1\n")  # fmt: skip
    case = tmp_path / "case.yaml"
    case.write_text(yaml.safe_dump({**inline, "loads": "loads.csv"}))
    from_csv, from_yaml = read_unbalanced(case), circuit_from_data(inline, "<test>")
    assert [(i.name, i.v_base_v, i.pieces) for i in from_csv.injections] == [
        (i.name, i.v_base_v, i.pieces) for i in from_yaml.injections
    ]
    delta = from_yaml.injections[1]
    units = [(p.node_from[1], p.node_to[1], p.p_w, p.q_var) for p in delta.pieces]
    assert units == [(1, 2, 4e3, 0.0), (2, 3, 5e3, 1e3)]


# --- the writer and the reader, over the class of load and unit shapes --------------------------

_ANY_KIND = st.sampled_from([*LOAD_MODELS.values(), GENERATOR_PQ])


@st.composite
def _injections(draw: st.DrawFn) -> Injection:
    """A load or grid-feeding unit of any kind on bus b: wye on 1-3 phases in any order with its
    neutral on the earth or on n, or delta one-phase, three-phase (a ring) or open."""
    kind = draw(_ANY_KIND)
    order = draw(st.permutations([1, 2, 3]))
    shape = draw(st.sampled_from(["wye", "delta1", "delta3", "open"]))
    if shape == "wye":
        n = draw(st.integers(1, 3))
        star = draw(st.sampled_from([0, 4]))
        ends = [(k, star) for k in order[:n]]
    elif shape == "delta1":
        ends = [(order[0], order[1])]
    else:
        ends = [(order[k], order[(k + 1) % 3]) for k in range(3 if shape == "delta3" else 2)]
    power = st.floats(-1e6, 1e6, allow_nan=False).filter(lambda x: x == 0.0 or abs(x) > 1e-3)
    same = draw(st.booleans())
    first = (draw(power), draw(power))
    powers = [first if same else (draw(power), draw(power)) for _ in ends]
    parameters = tuple(draw(st.floats(0.1, 3.0)) for _ in kind.parameters)
    if kind is GENERATOR_PQ:
        parameters = (draw(st.floats(0.5, 0.95)), draw(st.floats(1.05, 1.5)))
    if kind is LOAD_MODELS["zip"]:  # each axis's shares sum to 1: z, i and the rest
        parameters = tuple(x for a, b in (parameters[:2], parameters[3:5]) for x in (a, b, 1.0 - a - b))
    pieces = tuple(Piece(("b", f), ("b", t), p, q) for (f, t), (p, q) in zip(ends, powers, strict=True))
    return Injection("Load.x" if kind is not GENERATOR_PQ else "Generator.x", kind, draw(st.floats(100.0, 2e4)),
                     parameters, pieces)  # fmt: skip


@settings(max_examples=150, deadline=None)
@given(inj=_injections())
def test_every_load_shape_reads_back_as_written(inj: Injection) -> None:
    """Written (through YAML text) and read back, a load or unit is the same units on the same
    nodes with the same powers, law and voltage base: wye or delta, per phase or a total."""
    source = Branch("Vsource.grid", Vsource(n_phases=3), (Terminal("b", (1, 2, 3)), Terminal("b", (0, 0, 0))))
    circuit = PhaseCircuit("shapes", "<test>", 60.0, (), (source,), (inj,))
    text = yaml.safe_dump(case_data(circuit), sort_keys=False)
    (back,) = circuit_from_data(parse_yaml(text, "<test>"), "<test>").injections
    assert back.kind is inj.kind and back.parameters == inj.parameters
    assert back.v_base_v == pytest.approx(inj.v_base_v, rel=1e-15)
    assert [(p.node_from, p.node_to) for p in back.pieces] == [(p.node_from, p.node_to) for p in inj.pieces]
    for mine, theirs in zip(back.pieces, inj.pieces, strict=True):
        assert mine.p_w == pytest.approx(theirs.p_w, rel=1e-14, abs=1e-9)
        assert mine.q_var == pytest.approx(theirs.q_var, rel=1e-14, abs=1e-9)
