"""What flows in a feeder solved in phase coordinates (``mgflow.unbalanced.flows``), against
OpenDSS itself (dss-python: the same script solved to a 1e-12 tolerance, at the taps it settles
on): every element's conductor currents (CktElement.Currents), powers (Powers) and losses
(Losses), the circuit's losses (Circuit.Losses) and the source's power (Circuit.TotalPower).
Physical invariants: Kirchhoff's current law at every node, and the power balance (what the
sources deliver = what the loads draw + the series elements' losses + the shunts'). The voltage
profile's distances against shortest paths over OpenDSS's own line lengths.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from click.testing import CliRunner
from dss_opendss import engine, run_until_solve, windows_copy
from feeders import CASES, FEEDERS
from scipy.sparse.csgraph import connected_components, dijkstra
from unbalanced_opendss import _taps

from mgflow.cli import main
from mgflow.dss import read_dss
from mgflow.unbalanced.build import S_BASE_VA, NetworkSolution, round_off_floor_pu
from mgflow.unbalanced.feeder import solve_feeder
from mgflow.unbalanced.flows import ElementFlow, Flows, network_flows
from mgflow.unbalanced.from_dss import solve_dss

REL = 1e-6  # of the element's largest current (power: of its largest |V| |I|)
# element by element: the 4-bus cases, IEEE 13 and the LV feeder (34, 37 and 123 by Kirchhoff's law)
FLOW_FEEDERS = tuple(f for f in FEEDERS if f.startswith(("4Bus", "13Bus", "LVTestCase")))

_CONTROLS = ("regcontrol", "capcontrol", "energymeter", "monitor")  # they sense; they carry nothing


@dataclass(frozen=True)
class OpenDssFlows:
    currents_a: dict[str, np.ndarray]  # element name (lower-case) -> CktElement.Currents
    powers_va: dict[str, np.ndarray]
    losses_va: dict[str, complex]
    voltages_v: dict[str, complex]  # node name -> voltage to ground
    circuit_losses_va: complex
    total_power_va: complex
    taps: dict[str, tuple[float, ...]]
    lines: list[tuple[str, str, float, int, bool]]  # bus1, bus2, length, units code, is switch
    transformers: list[tuple[str, ...]]  # each transformer's buses
    source_bus: str  # the Vsource's


def _complex(flat: object) -> np.ndarray:
    values = np.asarray(flat, dtype=float)
    return values[0::2] + 1j * values[1::2]


def _bus(name: str) -> str:
    return name.split(".")[0].lower()


def _opendss_flows(script: Path, tmp: Path) -> OpenDssFlows:
    dss = engine()
    run_until_solve(dss, windows_copy(script.parent, tmp) / script.name)
    for command in ("set tolerance=1e-12", "set maxiterations=200", "set maxcontroliter=200"):
        dss.Text.Command = command
    circuit = dss.ActiveCircuit
    circuit.Solution.Solve()
    currents, powers, losses = {}, {}, {}
    for name in circuit.AllElementNames:
        circuit.SetActiveElement(name)
        element = circuit.ActiveCktElement
        if element.Enabled and element.NumTerminals > 0 and not name.lower().startswith(_CONTROLS):
            currents[name.lower()] = _complex(element.Currents)
            powers[name.lower()] = _complex(element.Powers) * 1e3
            losses[name.lower()] = complex(_complex(element.Losses)[0])
    lines = []
    k = circuit.Lines.First
    while k > 0:
        ln = circuit.Lines
        lines.append((_bus(ln.Bus1), _bus(ln.Bus2), float(ln.Length), int(ln.Units), bool(ln.IsSwitch)))
        k = ln.Next
    transformers = []
    k = circuit.Transformers.First
    while k > 0:
        transformers.append(tuple(_bus(b) for b in circuit.ActiveCktElement.BusNames))
        k = circuit.Transformers.Next
    names = [n.lower() for n in circuit.AllNodeNames]
    assert circuit.Vsources.Count > 0
    circuit.SetActiveElement(f"Vsource.{circuit.Vsources.AllNames[0]}")
    source_bus = _bus(circuit.ActiveCktElement.BusNames[0])
    return OpenDssFlows(
        currents,
        powers,
        losses,
        dict(zip(names, _complex(circuit.AllBusVolts).tolist(), strict=True)),
        complex(_complex(circuit.Losses)[0]),
        complex(_complex(circuit.TotalPower)[0]) * 1e3,
        _taps(dss),
        lines,
        transformers,
        source_bus,
    )


def _solved(feeder: str, tmp_path: Path) -> tuple[NetworkSolution, Flows, OpenDssFlows]:
    script = CASES / feeder
    truth = _opendss_flows(script, tmp_path)
    mine = solve_dss(read_dss(script), taps=truth.taps)
    return mine, network_flows(mine), truth


def _voltage_error_v(e: ElementFlow, mine: NetworkSolution, truth: OpenDssFlows) -> np.ndarray:
    """|V_mine - V_OpenDSS| at each of the element's conductors (zero on the earth)."""
    v = mine.voltages()
    return np.array([0.0 if k == 0 else abs(v[f"{bus}.{k}"] - truth.voltages_v[f"{bus}.{k}"]) for bus, k in e.node])


def _current_bound_a(e: ElementFlow, yprim: np.ndarray | None, dv: np.ndarray, theirs: np.ndarray) -> np.ndarray:
    """REL of the element's largest current, plus what the two solutions' voltage difference
    (each within 1e-6 p.u., tests/test_unbalanced_feeders.py) moves Yprim dV by: an element
    carrying next to nothing (a line to an open end, a switch of 1e6 S) is held to the current
    its voltages give, not to a share of its own tiny current."""
    bound = np.full(theirs.shape, REL * np.max(np.abs(theirs), initial=0.0))
    if yprim is not None:
        bound += np.abs(yprim) @ dv
    return bound


@pytest.mark.parametrize("feeder", FLOW_FEEDERS)
def test_element_currents_powers_losses_equal_opendss(feeder: str, tmp_path: Path) -> None:
    mine, flows, truth = _solved(feeder, tmp_path)
    yprims = {
        b.name.lower(): s.yprim_s for b, s in zip(mine.network.circuit.branches, mine.network.stamps, strict=True)
    }
    elements = {e.name.lower(): e for e in (*flows.branches, *flows.injections)}
    assert set(elements) == set(truth.currents_a), "the element sets differ"
    worst = 0.0
    for name, e in elements.items():
        theirs_i, theirs_s = truth.currents_a[name], truth.powers_va[name]
        assert e.current_a.shape == theirs_i.shape, name
        dv = _voltage_error_v(e, mine, truth)
        bound_i = _current_bound_a(e, yprims.get(name), dv, theirs_i)
        error_i = np.abs(e.current_a - theirs_i)
        assert np.all(error_i <= bound_i), (name, error_i, bound_i)
        v_abs = np.array([0.0 if k == 0 else abs(truth.voltages_v[f"{bus}.{k}"]) for bus, k in e.node])
        bound_s = v_abs * bound_i + np.abs(theirs_i) * dv + REL * np.max(np.abs(theirs_s), initial=0.0)
        assert np.all(np.abs(e.power_va - theirs_s) <= bound_s), name
        assert abs(e.losses_va - truth.losses_va[name]) <= np.sum(bound_s), name
        worst = max(worst, float(np.max(error_i / np.max(np.abs(theirs_i), initial=1e-300))))
    assert abs(flows.losses_va() - truth.circuit_losses_va) <= REL * abs(truth.circuit_losses_va)
    assert abs(flows.source_power_va() + truth.total_power_va) <= REL * abs(truth.total_power_va)


def _node_sums_a(flows: Flows, solved: NetworkSolution) -> np.ndarray:
    """The current every element draws from each node, summed (Kirchhoff: zero)."""
    nodes = solved.network.nodes
    total = np.zeros(len(nodes.names), dtype=complex)
    for e in (*flows.branches, *flows.injections):
        for (bus, k), i in zip(e.node, e.current_a.tolist(), strict=True):
            if k != 0:
                total[nodes.index[f"{bus}.{k}"]] += i
    return total


@pytest.mark.parametrize("feeder", [*FLOW_FEEDERS, "123Bus/IEEE123Master.dss", "37Bus/ieee37.dss"])
def test_kirchhoff_and_power_balance(feeder: str) -> None:
    """At every node the elements' currents sum to zero within the Newton's tolerance (1e-10 p.u.
    of the node's base current, or the round-off floor it stopped at); the sources deliver what
    the loads draw plus the losses and the shunts, up to sum |V_k| |sum I_k| (the exact identity
    sum over elements of V conj(I) = sum over nodes of V_k conj(sum I_k))."""
    solved = solve_dss(read_dss(CASES / feeder))
    flows = network_flows(solved)
    eq, v = solved.network.equations, solved.solution.v
    sums = _node_sums_a(flows, solved)
    tol_pu = 1e-10 + 2.0 * round_off_floor_pu(eq, v)
    assert np.max(np.abs(sums) * eq.v_base_v / S_BASE_VA) <= tol_pu
    imbalance = flows.source_power_va() - flows.load_power_va() - flows.losses_va() - flows.shunt_power_va()
    terms = sum(float(np.sum(np.abs(e.power_va))) for e in (*flows.branches, *flows.injections))
    assert abs(imbalance) <= float(np.sum(np.abs(v) * np.abs(sums))) + 1e3 * np.finfo(float).eps * terms
    assert flows.source_power_va().real > flows.load_power_va().real > 0.0


_UNITS_KM = {0: 1.0, 1: 1.609344, 2: 0.3048, 3: 1.0, 4: 1e-3, 5: 3.048e-4, 6: 2.54e-5, 7: 1e-5, 8: 1e-6}


def _shortest_km(truth: OpenDssFlows) -> dict[str, float]:
    """Each bus's shortest distance from the source's bus over OpenDSS's lines (Length in its
    Units, none read as km as mgflow reads it; switches and transformers zero): the buses joined
    at zero length merged first, then Dijkstra over the lines of positive length."""
    edges = [(a, b, 0.0 if switch else length * _UNITS_KM[units]) for a, b, length, units, switch in truth.lines]
    edges += [(t[0], other, 0.0) for t in truth.transformers for other in t[1:]]
    buses = sorted({x for a, b, _ in edges for x in (a, b)})
    index = {b: k for k, b in enumerate(buses)}

    def graph(pairs: list[tuple[str, str, float]], weight: bool) -> sp.csr_array:
        rows = [index[a] for a, _, _ in pairs] + [index[b] for _, b, _ in pairs]
        cols = [index[b] for _, b, _ in pairs] + [index[a] for a, _, _ in pairs]
        values = [w if weight else 1.0 for *_, w in pairs] * 2
        return sp.csr_array((values, (rows, cols)), shape=(len(buses), len(buses)))

    _, merged = connected_components(graph([e for e in edges if e[2] == 0.0], False), directed=False)
    n = int(merged.max()) + 1
    positive = [(a, b, w) for a, b, w in edges if w > 0.0]
    lengths = sp.csr_array(
        (
            [w for *_, w in positive],
            ([merged[index[a]] for a, _, _ in positive], [merged[index[b]] for _, b, _ in positive]),
        ),
        shape=(n, n),
    )
    distance = dijkstra(lengths, directed=False, indices=merged[index[truth.source_bus]])
    return {b: float(distance[merged[index[b]]]) for b in buses if np.isfinite(distance[merged[index[b]]])}


@pytest.mark.parametrize("feeder", ["13Bus/IEEE13Nodeckt.dss", "123Bus/IEEE123Master.dss"])
def test_profile_distances_are_line_lengths_along_the_feeder(feeder: str, tmp_path: Path) -> None:
    """Each segment of the voltage profile starts and ends at its buses' distances from the
    source: OpenDSS's line lengths summed along the shortest path (the feeders are radial)."""
    truth = _opendss_flows(CASES / feeder, tmp_path)
    result = solve_feeder(CASES / feeder)
    expected = _shortest_km(truth)
    rows = result.solution["profile"].records()
    assert {r["line"].lower() for r in rows} == {f"line.{n}" for n in _line_names(tmp_path, feeder)}
    for r in rows:
        assert r["distance_from_km"] == pytest.approx(expected[r["bus_from"]], rel=1e-12, abs=1e-12), r["id"]
        assert r["distance_to_km"] == pytest.approx(expected[r["bus_to"]], rel=1e-12, abs=1e-12), r["id"]
    nodes = {n["id"]: n["v_pu"] for n in result.solution["nodes"].records()}
    assert all(r["v_to_pu"] == nodes[f"{r['bus_to']}.{_node_of(r)}"] for r in rows)


def _line_names(tmp_path: Path, feeder: str) -> list[str]:
    dss = engine()
    run_until_solve(dss, windows_copy((CASES / feeder).parent, tmp_path / "names") / Path(feeder).name)
    return [n.lower() for n in dss.ActiveCircuit.Lines.AllNames]


def _node_of(row: dict[str, object]) -> int:
    return {"a": 1, "b": 2, "c": 3, "n": 4}[str(row["phase"])]


def test_ieee13_profile_reaches_652_at_5100_ft() -> None:
    """The farthest bus of the IEEE 13-node feeder, 652: 650-632 2000 ft, 632-670-671 667 + 1333,
    671-684 300, 684-652 800 (the regulators and the substation transformer add nothing)."""
    rows = solve_feeder(CASES / "13Bus/IEEE13Nodeckt.dss").solution["profile"].records()
    farthest = max(rows, key=lambda r: r["distance_to_km"])
    assert farthest["bus_to"] == "652"
    assert farthest["distance_to_km"] == pytest.approx(5100 * 0.3048 / 1000, rel=1e-12)


def test_cli_solve_feeder_writes_flows_and_plot(tmp_path: Path) -> None:
    """``--json`` carries the new tables and totals, ``--out`` their CSV, ``--plot`` the profile."""
    script = str(CASES / "13Bus/IEEE13Nodeckt.dss")
    runner = CliRunner()
    shown = runner.invoke(main, ["solve", script, "--json"])
    assert shown.exit_code == 0, shown.output
    data = json.loads(shown.stdout)
    t = data["totals"]
    # within what the regulated solution's mismatch (2e-8 p.u. of 1 MVA at a node) leaves unbalanced
    assert t["source_p_kw"] == pytest.approx(t["load_p_kw"] + t["loss_kw"] + t["shunt_p_kw"], rel=1e-6)
    assert sum(r["loss_kw"] for r in data["losses"] if r["role"] == "series") == pytest.approx(t["loss_kw"], rel=1e-12)
    written = runner.invoke(main, ["solve", script, "--out", str(tmp_path / "out"), "--plot", str(tmp_path / "fig")])
    assert written.exit_code == 0, written.output
    for table in ("currents", "losses", "injections", "profile"):
        assert (tmp_path / "out" / f"{table}.csv").read_text().count("\n") == len(data[table]) + 1
    assert (tmp_path / "fig" / "voltage_profile.png").read_bytes().startswith(b"\x89PNG")
    text = runner.invoke(main, ["solve", script])
    assert f"losses {t['loss_kw']:.2f} kW" in text.stdout


def test_plot_is_refused_for_a_balanced_case(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        main, ["solve", str(Path(__file__).resolve().parent.parent / "cases" / "hierarchical_12bus.yaml"), "--plot",
               str(tmp_path)]
    )  # fmt: skip
    assert result.exit_code == 2
    assert "--plot" in result.output and "OpenDSS" in result.output


def test_the_plot_draws_the_profile_table() -> None:
    """Each phase's line in the figure passes through its rows' (distance, |V|) at both ends, one
    segment apart from the next; the phases are a, b, c, each named in the legend."""
    pytest.importorskip("matplotlib")
    from mgflow.report.feeder_plot import PHASE_COLOURS, profile_figure

    result = solve_feeder(CASES / "13Bus/IEEE13Nodeckt.dss")
    rows = result.solution["profile"].records()
    fig = profile_figure(result)
    drawn = {line.get_label(): line for line in fig.axes[0].get_lines() if line.get_label().startswith("phase")}
    assert sorted(drawn) == ["phase a", "phase b", "phase c"]
    for label, line in drawn.items():
        phase = label.split()[1]
        mine = [r for r in rows if r["phase"] == phase]
        xs, ys = np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)
        assert np.array_equal(xs.reshape(-1, 3)[:, :2], [[r["distance_from_km"], r["distance_to_km"]] for r in mine])
        assert np.array_equal(ys.reshape(-1, 3)[:, :2], [[r["v_from_pu"], r["v_to_pu"]] for r in mine])
        assert np.all(np.isnan(xs[2::3]))
        assert line.get_color() == PHASE_COLOURS[phase]


@pytest.mark.parametrize(("feeder", "unitless"), [("123Bus/IEEE123Master.dss", 126), ("13Bus/IEEE13Nodeckt.dss", 0)])
def test_a_feeder_whose_lines_give_no_length_units_says_so(feeder: str, unitless: int) -> None:
    """IEEE 123's lines and linecodes name no units (its lengths are kft): the result notes how
    many, since its profile's km axis then holds kft; IEEE 13's lines all give theirs (its one
    switch has no length along the feeder)."""
    circuit = read_dss(CASES / feeder)
    counted = sum(
        1
        for o in circuit.of_class("Line")
        if o.props.get("Switch") is not True
        and o.props.get("Units", "none") == "none"  # impedances written on a line reset its units to none
        and ("LineCode" not in o.props or "Units" not in circuit.get("LineCode", str(o.props["LineCode"])).props)
    )
    assert counted == unitless
    notes = [n for n in solve_feeder(CASES / feeder).notes if "no length units" in n]
    assert len(notes) == (1 if unitless else 0)
    if unitless:
        assert notes[0].startswith(f"{unitless} line(s)")
