"""Split-phase services in the unbalanced YAML case: buses with the legs ``s1 s2`` of a
centre-tapped transformer (nodes 1 and 2, as OpenDSS's 8500-node feeder numbers them).

Truth: the same service written as an OpenDSS script and solved by OpenDSS (dss-python), node by
node, with the centre tap on the earth (``y.1.0 y.0.2``) and made explicit (``n``, node 4,
earthed through an impedance); the mirror symmetry of equal legs (a leg's voltage the other's
negative, no current in the centre tap or neutral); the tokenised phase strings read as the old
letters did wherever no leg is named; a bus or line mixing a b c with s1 s2 refused by name.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from feeders import CASES
from hypothesis import given
from hypothesis import strategies as st
from unbalanced_opendss import opendss_solve

from mgflow.case.unbalanced import circuit_from_data, phase_tokens, read_unbalanced
from mgflow.case.unbalanced_writer import case_data, write_case
from mgflow.dss import read_dss
from mgflow.errors import CaseError
from mgflow.unbalanced.build import GROUND, NetworkSolution, build_network, solve_network
from mgflow.unbalanced.circuit import PhaseCircuit
from mgflow.unbalanced.from_dss import phase_circuit

TOL_PU = 1e-6
KV_LEG = 0.12
# a triplex's conductors (two legs, the neutral): ohm, ohm and nF per km
R_TRIPLEX = [[0.52, 0.08, 0.08], [0.08, 0.52, 0.08], [0.08, 0.08, 0.74]]
X_TRIPLEX = [[0.30, 0.22, 0.21], [0.22, 0.30, 0.21], [0.21, 0.21, 0.33]]
C_TRIPLEX = [[40.0, -9.0, -11.0], [-9.0, 40.0, -11.0], [-11.0, -11.0, 42.0]]
# unequal 120 V loads on each leg, a 240 V load across them, a two-leg wye of 120 V units
LOADS = {"l1": ("s1", 3.0, 1.0), "l2": ("s2", 1.4, 0.3), "dryer": ("s1s2", 5.0, 1.2), "pair": ("both", 2.0, 0.4)}


def _lower(m: list[list[float]], n: int) -> str:
    return "[" + " | ".join(" ".join(repr(m[i][j]) for j in range(i + 1)) for i in range(n)) + "]"


def _script(neutral: bool, loads: dict[str, tuple[str, float, float]]) -> str:
    """The service as OpenDSS writes it: the centre tap on the earth (y.1.0 y.0.2) or on node 4."""
    tap = "4" if neutral else "0"
    n = 3 if neutral else 2
    legs = ".1.2.4" if neutral else ".1.2"
    lines = [
        "clear",
        "new circuit.sp basekv=12.47 pu=1.02 mvasc3=200 mvasc1=210",
        "new line.primary bus1=sourcebus.1 bus2=p.1 phases=1 length=2 r1=0.3 x1=0.6 c1=10",
        f"new transformer.ct phases=1 windings=3 buses=[p.1 y.1.{tap} y.{tap}.2] kvs=[7.2 {KV_LEG} {KV_LEG}]"
        " kvas=[25 25 25] %rs=[0.6 1.2 1.2] xhl=2.04 xht=2.04 xlt=1.36 %noloadloss=0.2 %imag=0.5",
        f"new line.triplex bus1=y{legs} bus2=h{legs} phases={n} length=0.03 rmatrix={_lower(R_TRIPLEX, n)}"
        f" xmatrix={_lower(X_TRIPLEX, n)} cmatrix={_lower(C_TRIPLEX, n)}",
    ]
    if neutral:
        lines += [
            "new reactor.gy phases=1 bus1=y.4 bus2=y.0 r=0.5 x=0.1",
            "new reactor.gh phases=1 bus1=h.4 bus2=h.0 r=20 x=0.05",
        ]
    star = ".4" if neutral else ".0"
    for name, (on, kw, kvar) in loads.items():
        band = "model=1 vminpu=0.5 vmaxpu=1.5"
        if on == "both":  # OpenDSS's two-phase wye: kV / sqrt 3 per unit, 120 V written as such
            where = f"h.1.2{star} phases=2 kv={2 * KV_LEG * math.sqrt(3.0) / 2.0!r}"
        elif on == "s1s2":
            where = f"h.1.2 phases=1 conn=delta kv={2 * KV_LEG!r}"
        else:
            where = f"h.{on[1]}{star} phases=1 kv={KV_LEG!r}"
        lines.append(f"new load.{name} bus1={where} kw={kw!r} kvar={kvar!r} {band}")
    lines += ["set voltagebases=[12.47 0.208]", "calcvoltagebases", "solve"]
    return "\n".join(lines) + "\n"


def _triplex(neutral: bool) -> dict[str, Any]:
    n = 3 if neutral else 2
    return {
        "r_matrix_ohm_per_km": [row[:n] for row in R_TRIPLEX[:n]],
        "x_matrix_ohm_per_km": [row[:n] for row in X_TRIPLEX[:n]],
        "c_matrix_nf_per_km": [row[:n] for row in C_TRIPLEX[:n]],
    }


def _case(neutral: bool, loads: dict[str, tuple[str, float, float]], core: bool = True) -> dict[str, Any]:
    """The service as a YAML case: a bus of legs s1 s2 (s1 s2 n with the centre tap explicit);
    without ``core``, a transformer of no no-load branch and no anti-float shunt."""
    legs = "s1 s2 n" if neutral else "s1 s2"
    centre = ("s1n", "ns2") if neutral else ("s1", "0s2")
    rows = []
    for name, (on, kw, kvar) in loads.items():
        row: dict[str, Any] = {"id": name, "bus": "h", "p_kw": kw, "q_kvar": kvar, "v_kv": KV_LEG}
        if on == "s1s2":
            row |= {"phases": "s1s2", "conn": "delta", "v_kv": 2 * KV_LEG}
        elif on == "both":  # two 120 V units, v_kv across both legs
            row |= {"phases": "s1s2" + ("n" if neutral else ""), "v_kv": 2 * KV_LEG}
        else:
            row["phases"] = on + ("n" if neutral else "")
        rows.append(row)
    buses = [{"id": "sourcebus"}, {"id": "p", "phases": "a"}, {"id": "y", "phases": legs}, {"id": "h", "phases": legs}]
    if neutral:
        buses[2]["ground"] = {"r_ohm": 0.5, "x_ohm": 0.1}
        buses[3]["ground"] = {"r_ohm": 20.0, "x_ohm": 0.05}
    winding = {"kva": 25, "pct_r": 1.2, "kv": KV_LEG, "bus": "y"}
    return {
        "mgflow": 1,
        "name": "split-phase service",
        "base": {"f_hz": 60, "v_kv": 12.47, "v_bases_kv": [12.47, 0.208]},
        "buses": buses,
        "sources": [{"id": "grid", "bus": "sourcebus", "kind": "slack", "v_pu": 1.02, "mvasc3_mva": 200,
                     "mvasc1_mva": 210}],
        "lines": [
            {"id": "primary", "from": "sourcebus", "to": "p", "phases": "a", "length_km": 2, "r1_ohm_per_km": 0.3,
             "x1_ohm_per_km": 0.6, "c1_nf_per_km": 10},
            {"id": "triplex", "from": "y", "to": "h", "length_km": 0.03, **_triplex(neutral)},
        ],
        "transformers": [{
            "id": "ct", "n_phases": 1, "w1": {"bus": "p", "phases": "a", "kv": 7.2, "kva": 25, "pct_r": 0.6},
            "w2": winding | {"phases": centre[0]}, "w3": winding | {"phases": centre[1]},
            "xhl_pct": 2.04, "xht_pct": 2.04, "xlt_pct": 1.36, "noloadloss_pct": 0.2 * core,
            "imag_pct": 0.5 * core, "ppm_antifloat": 1.0 * core,
        }],
        "loads": rows,
    }  # fmt: skip


def _solved(data: dict[str, Any]) -> tuple[PhaseCircuit, NetworkSolution]:
    circuit = circuit_from_data(data, "<test>")
    return circuit, solve_network(build_network(circuit), 1e-12)


@pytest.mark.parametrize("neutral", [False, True], ids=["earthed centre tap", "explicit centre tap"])
def test_split_phase_service_equals_opendss_node_by_node(neutral: bool, tmp_path: Path) -> None:
    script = tmp_path / "service.dss"
    script.write_text(_script(neutral, LOADS))
    truth = opendss_solve(script, tmp_path / "run")
    assert truth.converged
    _, mine = _solved(_case(neutral, LOADS))
    v = mine.voltages()
    assert set(v) == set(truth.voltages_v), "the same nodes: the legs are nodes 1 and 2"
    diff = {k: abs(v[k] - vt) / truth.base_v[k] for k, vt in truth.voltages_v.items()}
    worst = max(diff, key=diff.__getitem__)
    assert diff[worst] <= TOL_PU, f"node {worst} differs by {diff[worst]:.3e} p.u."
    # the loads are unequal: the legs are not each other's mirror (the check below is not vacuous)
    assert abs(v["h.1"] + v["h.2"]) > 1e-3 * abs(v["h.1"])


def _branch_currents_a(sol: NetworkSolution, name: str) -> np.ndarray:
    """The current (A) into each of a branch's conductors, terminal by terminal."""
    net, v = sol.network, sol.solution.v
    k = next(i for i, b in enumerate(net.circuit.branches) if b.name == name)
    nodes = np.asarray(net.stamps[k].nodes)
    v_cond = np.where(nodes == GROUND, 0.0, v[np.maximum(nodes, 0)])
    return np.asarray(net.stamps[k].yprim_s @ v_cond)


def _or_zero(top: float) -> st.SearchStrategy[float]:
    return st.one_of(st.just(0.0), st.floats(0.01, top))


@given(
    leg=st.tuples(st.floats(0.1, 6.0), _or_zero(2.0)),
    across=st.tuples(_or_zero(8.0), _or_zero(3.0)),
)
def test_equal_legs_mirror_each_other_and_leave_the_neutral_without_current(
    leg: tuple[float, float], across: tuple[float, float]
) -> None:
    """Equal loads on s1 and s2 (and any 240 V load across them) on a service whose legs are
    each other's mirror (equal half windings, a triplex symmetric in its legs): V(s2) = -V(s1)
    at every bus, and the neutral and centre-tap earth carry no current, as the antiphase leg
    currents cancel. OpenDSS's no-load branch sits at winding 2 alone, and its anti-float shunt at
    each winding's second end (w3's is s2, w2's the centre tap): left out, as they make the halves
    unequal (by 1e-6 of a leg's voltage for the shunt)."""
    loads = {"l1": ("s1", *leg), "l2": ("s2", *leg), "dryer": ("s1s2", *across)}
    _, sol = _solved(_case(True, loads, core=False))
    v = sol.voltages()
    for bus in ("y", "h"):
        assert abs(v[f"{bus}.1"] + v[f"{bus}.2"]) <= 1e-9 * abs(v[f"{bus}.1"]), bus
        assert abs(v[f"{bus}.4"]) <= 1e-9 * abs(v[f"{bus}.1"]), bus
    i = _branch_currents_a(sol, "Line.triplex")
    assert abs(i[2]) <= 1e-9 * max(abs(i[0]), 1e-3), "no current in the triplex's neutral"
    assert abs(i[0] + i[1]) <= 1e-9 * abs(i[0]), "the legs' currents are antiphase"


def test_a_two_leg_wye_load_is_two_units_of_half_its_voltage() -> None:
    """A wye load on both legs: a unit per leg, each on half of v_kv (legs in antiphase), its
    total split evenly; the delta pair s1s2 one unit across them on v_kv."""
    circuit, _ = _solved(_case(False, LOADS))
    by_name = {i.name: i for i in circuit.injections}
    pair, dryer = by_name["Load.pair"], by_name["Load.dryer"]
    assert pair.v_base_v == KV_LEG * 1e3 and dryer.v_base_v == 2 * KV_LEG * 1e3
    assert [(p.node_from, p.node_to, p.p_w) for p in pair.pieces] == [
        (("h", 1), ("h", 0), 1e3),
        (("h", 2), ("h", 0), 1e3),
    ]
    assert [(p.node_from, p.node_to) for p in dryer.pieces] == [(("h", 1), ("h", 2))]


# --- tokens and refusals ------------------------------------------------------------------------

_OLD = st.text(alphabet="abcn0", min_size=1, max_size=5)


@given(letters=_OLD)
def test_every_single_letter_phase_string_keeps_its_letters(letters: str) -> None:
    """The tokeniser reads every phase string of the old letters a b c n 0 as those letters."""
    assert phase_tokens(letters) == tuple(letters)


@pytest.mark.parametrize(
    ("text", "tokens"),
    [("s1s2", ("s1", "s2")), ("s1 s2 n", ("s1", "s2", "n")), ("0s2", ("0", "s2")), ("ns2", ("n", "s2")),
     ("s12", None), ("s3", None), ("ab d", None), ("", ())],
)  # fmt: skip
def test_phase_strings_are_read_token_by_token(text: str, tokens: tuple[str, ...] | None) -> None:
    assert phase_tokens(text) == tokens


@pytest.mark.parametrize(
    ("table", "row_id", "key", "change", "words"),
    [
        ("buses", "h", "phases", lambda d: d["buses"][3].update(phases="a s1 s2"), "a bus holds phases a b c or"),
        ("buses", "h", "phases", lambda d: d["buses"][3].update(phases="s1 s3"), "expected distinct conductors"),
        ("lines", "bad", "to_phases",
         lambda d: d["lines"].append({"id": "bad", "from": "p", "to": "h", "to_phases": "s1", "length_km": 1,
                                      "r1_ohm_per_km": 1, "x1_ohm_per_km": 1}), "a line's ends hold"),
        ("loads", "l1", "phases", lambda d: d["loads"][0].update(phases="a"), "not one of bus 'h''s phases (s1s2)"),
        ("sources", "g2", "phases",
         lambda d: d["sources"].append({"id": "g2", "bus": "h", "kind": "slack", "v_kv": 0.24}), "on both legs"),
        ("loads", "dryer", "p_kw", lambda d: d["loads"][2].update(p_kw={"s2s1": 1}), "its units: s1s2"),
    ],
)  # fmt: skip
def test_a_bad_split_phase_row_is_named(table: str, row_id: str, key: str, change: Any, words: str) -> None:
    data = _case(False, LOADS)
    change(data)
    with pytest.raises(CaseError, match=re.escape(words)) as err:
        circuit_from_data(data, "case.yaml")
    assert (err.value.file, err.value.table, err.value.row, err.value.key) == ("case.yaml", table, row_id, key)


# --- mgflow convert: a centre-tapped secondary's buses written with the legs s1 s2 --------------


def _converted(script: str, tmp_path: Path) -> tuple[dict[str, Any], PhaseCircuit, PhaseCircuit]:
    path = tmp_path / "service.dss"
    path.write_text(script)
    dss = phase_circuit(read_dss(path))
    return case_data(dss), dss, read_unbalanced(write_case(dss, tmp_path / "case.yaml")[0])


def test_a_converted_service_is_written_on_legs_and_solves_to_opendss(tmp_path: Path) -> None:
    """The earthed centre tap (y.1.0 y.0.2) converted: its buses on legs, the windings, loads and
    triplex named by them, the same terminals, and OpenDSS's answer. (The explicit centre tap's
    ground reactors, y.4 to y.0, have no reactors row yet: a reactor from n alone to earth.)"""
    data, dss, yml = _converted(_script(False, LOADS), tmp_path)
    phases = {row["id"]: row["phases"] for row in data["buses"]}
    assert (phases["y"], phases["h"], phases["p"], phases["sourcebus"]) == ("s1s2", "s1s2", "a", "abc")
    (ct,) = data["transformers"]
    assert (ct["w2"]["phases"], ct["w3"]["phases"]) == ("s1", "0s2")
    loads = {row["id"]: row for row in data["loads"]}
    assert (loads["l1"]["phases"], loads["l2"]["phases"], loads["pair"]["phases"]) == ("s1", "s2", "s1s2")
    assert loads["pair"]["v_kv"] == pytest.approx(2 * KV_LEG, rel=1e-15), "a wye on both legs: across both"
    assert (loads["dryer"]["phases"], loads["dryer"]["conn"]) == ("s1s2", "delta")
    assert {b.name: b.terminals for b in yml.branches} == {b.name: b.terminals for b in dss.branches}
    truth = opendss_solve(tmp_path / "service.dss", tmp_path / "run")
    v = solve_network(build_network(yml), 1e-12).voltages()
    assert set(v) == set(truth.voltages_v)
    assert max(abs(v[k] - vt) / truth.base_v[k] for k, vt in truth.voltages_v.items()) <= TOL_PU


def test_a_service_the_legs_cannot_hold_keeps_its_node_letters(tmp_path: Path) -> None:
    """A two-phase wye capacitor on the legs (OpenDSS's kV / sqrt 3 per unit, which a bank on
    both legs s1 s2 is refused for): the service's buses stay a b, and the case still solves to
    the script's answer."""
    script = _script(False, LOADS).replace(
        "set voltagebases", "new capacitor.c bus1=h.1.2 phases=2 kvar=2 kv=0.208\nset voltagebases"
    )
    data, dss, yml = _converted(script, tmp_path)
    phases = {row["id"]: row["phases"] for row in data["buses"]}
    assert (phases["y"], phases["h"]) == ("ab", "ab")
    v, v_dss = (solve_network(build_network(c), 1e-12).voltages() for c in (yml, dss))
    assert max(abs(v[k] - v_dss[k]) for k in v_dss) <= 1e-9 * KV_LEG * 1e3


def test_the_8500_node_feeder_s_secondaries_are_written_on_legs() -> None:
    """Its 1177 centre-tapped transformers (buses=[x.1 y.1.0 y.0.2]) and the triplex-fed buses
    behind them: on legs s1 s2; no other bus (test_unbalanced_yaml's round trip solves the case)."""
    data = case_data(phase_circuit(read_dss(CASES / "8500-Node" / "Master.dss")))
    on_legs = {row["id"] for row in data["buses"] if row["phases"] == "s1s2"}
    codes = {c["id"]: c for c in data.get("xfmrcodes", [])}

    def n_phases(row: dict[str, Any]) -> Any:  # the row's own, else its xfmrcode's
        return row["n_phases"] if "n_phases" in row else codes[row["xfmrcode"]]["n_phases"]

    centre = [r for r in data["transformers"] if r.get("w3") and n_phases(r) == 1]
    assert len(centre) == 1177 and all((r["w2"]["phases"], r["w3"]["phases"]) == ("s1", "0s2") for r in centre)
    assert {r["w2"]["bus"] for r in centre} <= on_legs
    assert all(
        set(phase_tokens(row["phases"]) or ()) <= {"a", "b", "c", "n"}
        for row in data["buses"]
        if row["id"] not in on_legs
    )
    two_leg = [row for row in data["loads"] if row["bus"] in on_legs]
    assert len(two_leg) == 1177 and all(row["phases"] == "s1s2" for row in two_leg)
    assert {row["to"] for row in data["lines"] if row.get("phases") == "s1s2"} | {
        r["w2"]["bus"] for r in centre
    } == on_legs
