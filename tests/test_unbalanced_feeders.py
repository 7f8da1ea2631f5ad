"""The shipped OpenDSS feeders solved in phase coordinates (``mgflow.unbalanced.from_dss``) against
OpenDSS itself (dss-python, a second implementation: the same files compiled and solved to a
1e-12 tolerance): every node's complex voltage within 1e-6 p.u. of its bus's base, at OpenDSS's
final taps where regulators act. Also the rules the feeders lean on, on small circuits: the nodes
a terminal's conductors land on, and a generator's law in and out of its band.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from dss_opendss import engine, run_until_solve, windows_copy
from feeders import CASES, FEEDERS
from hypothesis import given, settings
from hypothesis import strategies as st
from unbalanced_opendss import OpenDssSolution, opendss_solve, two_bus_script

from mgflow.dss import DssCircuit, read_dss
from mgflow.errors import CaseError
from mgflow.unbalanced import dss_branches
from mgflow.unbalanced.build import NetworkSolution, branch_stamp
from mgflow.unbalanced.from_dss import phase_circuit, solve_dss
from mgflow.unbalanced.network import Nodes, Stamp
from mgflow.unbalanced.regcontrol import RegulatedSolution, solve_regulated

TOL_PU = 1e-6


def _differences_pu(mine: NetworkSolution, truth: OpenDssSolution) -> dict[str, float]:
    v = mine.voltages()
    assert set(v) == set(truth.voltages_v), "the node sets differ"
    return {name: abs(v[name] - vt) / truth.base_v[name] for name, vt in truth.voltages_v.items()}


def _solved(feeder: str, tmp_path: Path) -> tuple[NetworkSolution, OpenDssSolution]:
    script = CASES / feeder
    truth = opendss_solve(script, tmp_path)
    assert truth.converged or feeder.startswith("4Bus"), f"OpenDSS did not converge on {feeder}"
    return solve_dss(read_dss(script), taps=truth.taps), truth


@pytest.mark.parametrize("feeder", FEEDERS)
def test_feeder_node_voltages_equal_opendss(feeder: str, tmp_path: Path) -> None:
    mine, truth = _solved(feeder, tmp_path)
    diff = _differences_pu(mine, truth)
    worst = max(diff, key=diff.__getitem__)
    assert diff[worst] <= TOL_PU, f"{feeder}: node {worst} differs by {diff[worst]:.3e} p.u."
    bases = dict(zip(mine.network.nodes.names, mine.network.v_base_v, strict=True))  # Calcvoltagebases'
    assert all(bases[n] == pytest.approx(truth.base_v[n], rel=1e-12) for n in bases)


def _stamp_of(cls: str, circuit: DssCircuit, name: str, nodes: Nodes) -> Stamp | None:
    obj = circuit.get(cls, name)
    mapped = {"Line": dss_branches.line_branch, "Vsource": dss_branches.vsource_branch}
    mapped |= {"Capacitor": dss_branches.capacitor_branch, "Reactor": dss_branches.reactor_branch}
    mapped |= {"Transformer": dss_branches.transformer_branch}
    branch = mapped[cls](obj, circuit)
    return None if branch is None else branch_stamp(branch, nodes, circuit.base_frequency_hz)


def _check_every_element(script: Path, tmp_path: Path) -> int:
    """Each enabled Vsource, Line, Transformer, Capacitor and Reactor of the script at its first
    Solve: its Yprim equals OpenDSS's CktElement.Yprim to 1e-9 of its largest entry, on the nodes
    OpenDSS connects it to. Returns how many were checked."""
    dss = engine()
    run_until_solve(dss, windows_copy(script.parent, tmp_path) / script.name)
    dss.ActiveCircuit.Solution.BuildYMatrix(1, 0)
    circuit, nodes = read_dss(script), Nodes()
    checked = 0
    for full_name in dss.ActiveCircuit.AllElementNames:
        cls, _, name = full_name.partition(".")
        dss.ActiveCircuit.SetActiveElement(full_name)
        element = dss.ActiveCircuit.ActiveCktElement
        if cls not in ("Vsource", "Line", "Transformer", "Capacitor", "Reactor") or not element.Enabled:
            continue
        stamp = _stamp_of(cls, circuit, name, nodes)
        assert stamp is not None, full_name
        flat = np.asarray(element.Yprim, dtype=float)
        theirs = (flat[0::2] + 1j * flat[1::2]).reshape(stamp.yprim_s.shape).T
        assert np.max(abs(stamp.yprim_s - theirs)) <= 1e-9 * np.max(abs(theirs)), full_name
        per_terminal = len(element.NodeOrder) // len(element.BusNames)
        ends = [b.split(".")[0].lower() for b in element.BusNames for _ in range(per_terminal)]
        named = [f"{bus}.{k}" for bus, k in zip(ends, element.NodeOrder, strict=True) if k != 0]
        assert [nodes.names[k] for k in stamp.nodes if k >= 0] == named, full_name
        checked += 1
    return checked


@pytest.mark.parametrize("feeder", [*FEEDERS, "8500-Node/Master.dss"])
def test_every_element_yprim_and_nodes_equal_opendss(feeder: str, tmp_path: Path) -> None:
    assert _check_every_element(CASES / feeder, tmp_path) > 0


# Elements the feeders use little or not at all, each form of their data.
_ELEMENTS = """clear
new circuit.e basekv=12.47 isc3=8000 isc1=7000
new linecode.mi3 nphases=3 r1=0.3 x1=0.6 r0=0.7 x0=1.9 c1=12 c0=5 units=mi
new linecode.b4 nphases=4 rmatrix=[0.3 | 0.1 0.3 | 0.1 0.1 0.3 | 0.1 0.1 0.1 0.5] units=km
~ xmatrix=[0.8 | 0.3 0.8 | 0.3 0.3 0.8 | 0.3 0.3 0.3 0.9] cmatrix=[9 | -2 9 | -2 -2 9 | -1 -1 -1 8] kron=yes
new linecode.bseq nphases=3 r1=0.1 x1=0.3 r0=0.4 x0=1.1 b1=3.2 b0=1.4 units=kft
new line.a bus1=sourcebus bus2=b2 linecode=mi3 length=2000 units=ft
new line.b bus1=b2 bus2=b3 units=km linecode=b4 length=0.4
new line.c bus1=b3 bus2=b4 linecode=bseq length=1.5 units=km
new line.d bus1=b4.1 bus2=b5.1 phases=1 r1=0.2 x1=0.4 c1=3 length=2
new line.e bus1=b4 bus2=b6 rmatrix=[0.2 | 0.05 0.2 | 0.05 0.05 0.2] xmatrix=[0.6 | 0.2 0.6 | 0.2 0.2 0.6] length=0.7
new line.f bus1=b6 bus2=b7 switch=yes
new transformer.dy phases=3 windings=2 buses=[b7 b8] conns=[delta wye] kvs=[12.47 0.48] kvas=[500 500]
~ %rs=[0.6 0.6] xhl=5 %noloadloss=0.2 %imag=0.5 taps=[1.0125 0.975]
new transformer.yd phases=3 windings=2 buses=[b7 b9] conns=[wye delta] kvs=[12.47 4.16] kvas=[800 800] xhl=6
~ leadlag=lead wdg=1 rneut=5 xneut=2
new transformer.t3 phases=3 windings=3 buses=[b7 b10 b11] conns=[wye wye delta] kvs=[12.47 4.16 0.48]
~ kvas=[1000 600 400] %rs=[0.4 0.5 0.6] xhl=7 xht=9 xlt=4
new transformer.ct phases=1 windings=3 buses=[b7.2 b12.1.0 b12.0.2] kvs=[7.2 0.12 0.12] kvas=[50 50 50]
~ %loadloss=1.2 xhl=2.04 xht=2.04 xlt=1.36
new xfmrcode.c1 phases=3 windings=2 conns=[wye wye] kvs=[12.47 4.16] kvas=[300 300] xhl=4 %rs=[0.7 0.7]
new transformer.bycode buses=[b7 b13] xfmrcode=c1
new capacitor.cw bus1=b7 kvar=600 kv=12.47
new capacitor.cd bus1=b8 kvar=[100 150] kv=0.48 conn=delta states=[1 0]
new capacitor.c1 bus1=b10.3 phases=1 kvar=50 kv=2.4
new capacitor.cdd bus1=b10.1.2 phases=1 kvar=60 kv=4.16 conn=delta
new reactor.rk bus1=b9 kvar=300 kv=4.16
new reactor.rx bus1=b10 bus2=b14 x=1.5 r=0.2
new reactor.rz bus1=b11 z1=[0.1 0.4] z0=[0.3 1.2]
new reactor.rd bus1=b13 kvar=200 kv=4.16 conn=delta
set voltagebases=[12.47 4.16 0.48 0.208]
calcvoltagebases
solve
"""


def test_every_element_form_equals_opendss(tmp_path: Path) -> None:
    """Linecodes in miles on a line in feet, Kron-reduced four-wire codes, B1/B0, lines by their
    own sequence data or matrices, switches; Dy, Yd (lead, neutral impedance), three-winding and
    centre-tapped transformers, %loadloss, taps, XfmrCode; capacitors wye, delta, stepped,
    one-phase; reactors by kvar, R+jX, sequence data and delta: each Yprim and its nodes as OpenDSS's,
    and the node voltages."""
    path = tmp_path / "elements.dss"
    path.write_text(_ELEMENTS)
    assert _check_every_element(path, tmp_path / "run") == 20  # the source, 6 lines, 5 transformers, 4 + 4 shunts
    truth = opendss_solve(path, tmp_path / "solve")
    assert max(_differences_pu(solve_dss(read_dss(path)), truth).values()) <= TOL_PU


def _round_off_sensitivity_pu(mine: NetworkSolution) -> np.ndarray:
    """How far round-off alone can move each node's voltage (p.u.): Y^-1 of a current error of one
    ulp of sum |Y_kj| |V_j| at every node, the largest of a few random phasings of it."""
    eq, v = mine.network.equations, mine.solution.v
    noise = np.finfo(float).eps * (abs(eq.y) @ abs(v))
    lu = spla.splu(eq.y.tocsc())
    rng = np.random.default_rng(0)
    shifts = [abs(lu.solve(noise * np.exp(2j * np.pi * rng.random(v.size)))) for _ in range(4)]
    return np.asarray(np.max(shifts, axis=0) / mine.network.v_base_v)


def test_8500_node_voltages_and_taps_equal_opendss(tmp_path: Path) -> None:
    """The 8500-node feeder (balanced loads), its twelve regulators' loop run from the script's
    taps: it ends on OpenDSS's taps, and every node's voltage equals OpenDSS's. Ten conductors
    of its switches float (a three-phase switch on ``bus.2`` puts its third conductor on a node
    nothing else reaches but the switch's own capacitance): round-off alone moves them by
    ~1e-4 p.u. in either program; they are held to that bound, every other node to 1e-6."""
    script = CASES / "8500-Node/Master.dss"
    truth = opendss_solve(script, tmp_path)
    regulated = _settled_on_opendss_taps(script, truth)
    mine = regulated.solution
    diff = _differences_pu(mine, truth)
    sensitivity = dict(zip(mine.network.nodes.names, _round_off_sensitivity_pu(mine), strict=True))
    well = {n: d for n, d in diff.items() if sensitivity[n] <= 1e-2 * TOL_PU}
    worst = max(well, key=well.__getitem__)
    assert well[worst] <= TOL_PU, f"node {worst} differs by {well[worst]:.3e} p.u."
    for name in set(diff) - set(well):
        assert diff[name] <= sensitivity[name], (name, diff[name], sensitivity[name])
    assert len(well) > 0.99 * len(diff)
    capcontrols = {o.name for o in read_dss(script).of_class("CapControl") if o.enabled}
    noted = [n for n in mine.network.notes if n.startswith("CapControl.")]
    assert len(noted) == len(capcontrols) > 0  # each one noted: its capacitor as the script has it


def _settled_on_opendss_taps(script: Path, truth: OpenDssSolution) -> RegulatedSolution:
    """RegControl's static loop from the script's taps: every regulator ends on OpenDSS's tap
    (to the step), in its band or at a tap limit."""
    mine = solve_regulated(phase_circuit(read_dss(script)))
    assert len(mine.regulators) > 0
    for state in mine.regulators:
        theirs = truth.taps[state.transformer.lower()]
        assert mine.taps[state.transformer.lower()] == pytest.approx(theirs, abs=1e-9), state.name
    circuit = read_dss(script)
    for state in mine.regulators:
        reg = dss_branches.regulator(circuit.get("RegControl", state.name), circuit)
        in_band = abs(reg.vreg_v - state.v_control_v) <= reg.band_v / 2
        assert in_band or state.tap_pu in (reg.min_tap_pu, reg.max_tap_pu), state
    return mine


@pytest.mark.parametrize(
    "feeder", ["13Bus/IEEE13Nodeckt.dss", "34Bus/ieee34Mod1.dss", "37Bus/ieee37.dss", "123Bus/IEEE123Master.dss"]
)
def test_regulator_loop_settles_on_opendss_taps(feeder: str, tmp_path: Path) -> None:
    """From the script's taps the loop ends on OpenDSS's taps, and the network then equals OpenDSS's."""
    script = CASES / feeder
    truth = opendss_solve(script, tmp_path)
    mine = _settled_on_opendss_taps(script, truth)
    diff = _differences_pu(mine.solution, truth)
    assert max(diff.values()) <= TOL_PU


def _two_bus_error_pu(source: str, tmp_path: Path) -> tuple[float, float]:
    """(worst difference from OpenDSS, |V| at b2 in p.u.) of a source and a load at b2."""
    script = two_bus_script(source)
    path = tmp_path / "two_bus.dss"
    path.write_text(script)
    truth = opendss_solve(path, tmp_path / "run")
    mine = solve_dss(read_dss(path))
    return max(_differences_pu(mine, truth).values()), abs(mine.voltages()["b2.1"]) / truth.base_v["b2.1"]


@pytest.mark.parametrize(
    "pv",
    [
        "pmpp=500 kva=600 irradiance=0.8 pf=0.95",  # Q from PF
        "pmpp=500 kva=450 irradiance=1 kvar=300",  # P cut back to the kVA rating
        "pmpp=500 kva=600 irradiance=1 %pmpp=50 kvar=-200",  # P capped at %Pmpp
        "pmpp=500 kva=600 irradiance=0.1",  # below the cut-in: off
        "pmpp=500 kva=600 irradiance=1 vminpu=1.02",  # below its band: an admittance
        "phases=1 bus1=b2.2 kv=7.2 pmpp=50 kva=60 irradiance=1 kvar=20",
    ],
)
def test_pvsystem_equals_opendss(pv: str, tmp_path: Path) -> None:
    """A PVSystem (model 1) feeding its panel's power within its ratings, by the generator's law."""
    worst, _ = _two_bus_error_pu(f"new pvsystem.p1 bus1=b2 kv=12.47 {pv}", tmp_path)
    assert worst <= TOL_PU


_LOAD_BUSES = {
    ("wye", 1): "b2.2 kv=7.2",
    ("wye", 2): "b2.1.3 kv=12.47",
    ("wye", 3): "b2 kv=12.47",
    ("delta", 1): "b2.1.2 kv=12.47",
    ("delta", 2): "b2.1.2.3 kv=12.47",
    ("delta", 3): "b2 kv=12.47",
}


@pytest.mark.parametrize("model", range(1, 9))
@pytest.mark.parametrize(("conn", "phases"), list(_LOAD_BUSES))
@pytest.mark.parametrize("vminpu", [0.9, 0.995])  # in the band; on its ramp below vminpu
def test_load_models_and_connections_equal_opendss(
    model: int, conn: str, phases: int, vminpu: float, tmp_path: Path
) -> None:
    """Each OpenDSS load model on each connection (wye to the earth, 1-phase delta, open delta,
    delta), its |V| on the base OpenDSS gives it, in its band and below it."""
    zipv = " zipv=[0.3 0.3 0.4 0.2 0.3 0.5 0.6]" if model == 8 else ""
    load = (
        f"new load.x phases={phases} conn={conn} bus1={_LOAD_BUSES[conn, phases]} kw=900 kvar=400 "
        f"model={model} vminpu={vminpu}{zipv}"
    )
    worst, v_b2 = _two_bus_error_pu(load, tmp_path)
    assert worst <= TOL_PU
    assert (v_b2 < vminpu) == (vminpu > 0.99)  # each case on the side of the band it means (at b2.1)


@pytest.mark.parametrize("model", range(1, 9))
@pytest.mark.parametrize("status", ["variable", "fixed"])
def test_load_multiplier_scales_as_opendss(model: int, status: str, tmp_path: Path) -> None:
    """``Set loadmult``: a variable load's rated powers scaled (models 6 and 7: P alone, their Q
    is the rated kvar's), a fixed one's not."""
    zipv = " zipv=[0.3 0.3 0.4 0.2 0.3 0.5 0.6]" if model == 8 else ""
    load = f"new load.x bus1=b2 kw=2000 kvar=900 kv=12.47 model={model} status={status}{zipv}\nset loadmult=0.7"
    worst, _ = _two_bus_error_pu(load, tmp_path)
    assert worst <= TOL_PU


@pytest.mark.parametrize(
    "source",
    [
        "basekv=12.47 pu=1.03 angle=15 mvasc3=150 mvasc1=120 x1r1=6 x0r0=2",
        "basekv=12.47 isc3=5000 isc1=4000",
        "basekv=12.47 r1=0.2 x1=1.1 r0=0.5 x0=3.3",
        "basekv=12.47 z1=[0.2 1.1] z0=[0.5 3.3] z2=[0.25 1.0]",
        "basekv=12.47 puz1=[0.01 0.06] puz0=[0.03 0.15] basemva=50",
    ],
)
def test_vsource_forms_equal_opendss(source: str, tmp_path: Path) -> None:
    """The circuit's source by short-circuit powers, currents, ohms (Z2 apart) or per unit, and
    a second Vsource behind a line: Yprims, nodes and node voltages as OpenDSS's."""
    path = tmp_path / "sources.dss"
    path.write_text(
        f"clear\nnew circuit.s {source}\nnew line.l1 bus1=sourcebus bus2=b2 length=2 units=km\n"
        "new vsource.v2 bus1=b3 basekv=12.47 pu=0.98 angle=-5 mvasc3=80 mvasc1=60\n"
        "new line.l2 bus1=b2 bus2=b3 length=4 units=km\nnew load.x bus1=b2 kw=2000 kvar=800 kv=12.47\n"
        "set voltagebases=[12.47]\ncalcvoltagebases\nsolve\n"
    )
    assert _check_every_element(path, tmp_path / "run") == 4
    truth = opendss_solve(path, tmp_path / "solve")
    assert max(_differences_pu(solve_dss(read_dss(path)), truth).values()) <= TOL_PU


_GEOMETRY = """clear
new circuit.g basekv=12.47
new wiredata.ph runits=mi rac=0.306 gmrunits=ft gmrac=0.0244 radunits=in diam=0.721
new wiredata.nt rdc=0.5 runits=km gmrunits=cm radius=0.4 radunits=cm
new linegeometry.kept nconds=4 nphases=3 reduce=no
~ cond=1 wire=ph units=ft x=-4 h=28
~ cond=2 wire=ph units=ft x=-1.5 h=28
~ cond=3 wire=ph units=ft x=3 h=28
~ cond=4 wire=nt units=m x=0 h=7.3
new linegeometry.reduced nconds=4 nphases=3 reduce=yes
~ cond=1 wire=ph units=ft x=-4 h=28
~ cond=2 wire=ph units=ft x=-1.5 h=28
~ cond=3 wire=ph units=ft x=3 h=28
~ cond=4 wire=nt units=ft x=0 h=24
new line.g1 bus1=sourcebus.1.2.3.4 bus2=b2.1.2.3.4 geometry=kept length=0.6 units=km earthmodel={model}
new line.g2 bus1=sourcebus bus2=b3 geometry=reduced length=1800 units=ft earthmodel={model}
new reactor.gn bus1=b2.4 phases=1 x=0.5 r=0.1
new load.x bus1=b2.1.2.3.4 kw=1500 kvar=500 kv=12.47
new load.y bus1=b3 kw=900 kvar=300 kv=12.47
set voltagebases=[12.47]
calcvoltagebases
solve
"""


@pytest.mark.parametrize("model", ["carson", "fullcarson", "deri"])
def test_geometry_lines_equal_opendss(model: str, tmp_path: Path) -> None:
    """Lines by geometry and wire data in mixed units, the neutral kept as a fourth conductor (a
    wye load on it, grounded through a reactor) or Kron-reduced, under each earth model."""
    path = tmp_path / "geometry.dss"
    path.write_text(_GEOMETRY.format(model=model))
    assert _check_every_element(path, tmp_path / "run") == 4
    truth = opendss_solve(path, tmp_path / "solve")
    assert max(_differences_pu(solve_dss(read_dss(path)), truth).values()) <= TOL_PU


_POWER_SPECS = [
    "kw=900 pf=-0.9",
    "kw=900 kvar=300 pf=0.8",
    "kw=900 pf=0.8 kvar=300",
    "kvar=300 kw=900",
    "kvar=300 pf=0.8 kw=900",
    "kw=900 kva=1000 pf=0.85",
    "kva=1000 pf=0.85 kw=500",
    "kw=900 kvar=300 kva=800",
    "kva=800 kvar=300",
]


@pytest.mark.parametrize("spec", _POWER_SPECS)
@pytest.mark.parametrize("cls", ["load", "generator"])
def test_rated_powers_resolve_as_opendss(cls: str, spec: str, tmp_path: Path) -> None:
    """kW, kvar, PF and kVA in any order: a load's last of kW, kvar, kVA decides; a generator's
    kvar sets its PF, which its kW keeps (the powers OpenDSS then draws or feeds)."""
    worst, _ = _two_bus_error_pu(f"new {cls}.x bus1=b2 kv=12.47 {spec}", tmp_path)
    assert worst <= TOL_PU


_NODE_LISTS = st.lists(st.integers(1, 3), min_size=0, max_size=3)


@settings(max_examples=12, deadline=None)
@given(ends=st.tuples(_NODE_LISTS, _NODE_LISTS))
def test_terminal_nodes_as_opendss_names_them(ends: tuple[list[int], list[int]], tmp_path_factory) -> None:  # type: ignore[no-untyped-def]
    """A three-phase switch between buses that list any few nodes, a capacitor behind it: the nodes
    named and their voltages equal OpenDSS's (the listed nodes replace the first of the defaults)."""
    folder = tmp_path_factory.mktemp("nodes")
    buses = ["b2" + "".join(f".{k}" for k in ends[0]), "b3" + "".join(f".{k}" for k in ends[1])]
    script = (
        "clear\nnew circuit.t basekv=12.47 mvasc3=2000 mvasc1=2100\n"
        "new line.l1 bus1=sourcebus bus2=b2 length=1 units=km\n"
        f"new line.sw bus1={buses[0]} bus2={buses[1]} switch=yes\n"
        "new load.l bus1=b2.1.2.3 kw=500 kvar=200 kv=12.47\n"
        "new capacitor.c bus1=b3.1.2.3 kvar=300 kv=12.47\n"
        "set voltagebases=[12.47]\ncalcvoltagebases\nsolve\n"
    )
    path = folder / "nodes.dss"
    path.write_text(script)
    truth = opendss_solve(path, folder / "run")
    mine = solve_dss(read_dss(path))
    diff = _differences_pu(mine, truth)
    # the switch's unlisted conductors may float: compare where round-off cannot move them
    sensitivity = dict(zip(mine.network.nodes.names, _round_off_sensitivity_pu(mine), strict=True))
    assert all(d <= TOL_PU for n, d in diff.items() if sensitivity[n] <= 1e-2 * TOL_PU)


@pytest.mark.parametrize("vminpu", [0.8, 1.02])  # the generator in its band, then below it
@pytest.mark.parametrize("conn", ["wye", "delta"])
def test_generator_model_1_equals_opendss(vminpu: float, conn: str, tmp_path: Path) -> None:
    """A generator feeding constant P, Q in its band and the admittance at vminpu below it."""
    generator = f"new generator.g1 bus1=b2 kw=1200 kvar=300 kv=12.47 model=1 conn={conn} vminpu={vminpu} vmaxpu=1.1"
    worst, v_b2 = _two_bus_error_pu(generator, tmp_path)
    assert (v_b2 < vminpu) == (vminpu > 1.0)  # each case is on the side of the band it means
    assert worst <= TOL_PU


_HEAD = "clear\nnew circuit.r basekv=12.47\nnew line.l1 bus1=sourcebus bus2=b2 length=1 units=km\n"
_WIRES = (
    "new linespacing.s1 nconds=3 nphases=3 units=m x=[-1 0 1] h=[10 10 10]\n"
    "new wiredata.w1 gmrac=0.01 radius=0.012 rac=0.3 runits=km gmrunits=m radunits=m\n"
)
_SPACED_LINE = "new line.l2 bus1=b2 bus2=b3 spacing=s1 wires=[w1 w1 w1] length=1 units=km\n"
_XFMR = "new transformer.t1 phases=1 buses=[b2.1 b3.1] kvs=[7.2 7.2] kvas=[1000 1000]\n"


@pytest.mark.parametrize(
    ("lines", "cls", "name", "key"),
    [
        ("new generator.g1 bus1=b2 kw=100 model=3\n", "Generator", "g1", "Model"),
        ("new pvsystem.p1 bus1=b2 pmpp=100 kva=100 model=2\n", "PVSystem", "p1", "Model"),
        ("new capacitor.c1 bus1=b2 cmatrix=[10 | -2 10 | -1 -2 10] xl=3\n", "Capacitor", "c1", "XL"),
        ("new capacitor.c1 bus1=b2 conn=delta cmatrix=[10 | -2 10 | -1 -2 10]\n", "Capacitor", "c1", "Conn"),
        (
            _WIRES + "new line.l2 bus1=b2 bus2=b3 wires=[w1 w1 w1] spacing=s1 length=1 units=km\n",
            "Line",
            "l2",
            "Wires",
        ),
        (
            _WIRES + "new linegeometry.g1 nconds=3 nphases=2 reduce=no\n"
            "~ cond=1 wire=w1 x=-1 h=10\n~ cond=2 wire=w1 x=0 h=10\n~ cond=3 wire=w1 x=1 h=9\n"
            "new linegeometry.g2 like=g1 reduce=yes\n" + "new line.l2 bus1=b2 bus2=b3 geometry=g2 length=1 units=km\n",
            "LineGeometry",
            "g2",
            "Reduce",
        ),
        ("new capacitor.c1 bus1=b2 numsteps=2 cuf=[1] xl=[3 3]\n", "Capacitor", "c1", "Cuf"),
        ("new reactor.x1 bus1=b2 xmatrix=[5 | 1 5 | 1 1 5]\n", "Reactor", "x1", "RMatrix"),
        ("new reactor.x1 bus1=b2 conn=delta z1=[1 5]\n", "Reactor", "x1", "Conn"),
        ("new reactor.x1 bus1=b2 lmh=10 lcurve=c1\n", "Reactor", "x1", "LCurve"),
        (_XFMR + "new regcontrol.r1 transformer=t1 winding=2 vlimit=125\n", "RegControl", "r1", "VLimit"),
    ],
)
def test_unmapped_objects_are_refused_by_name(lines: str, cls: str, name: str, key: str, tmp_path: Path) -> None:
    """What the phase network does not model is a CaseError naming the file and line of the
    object, its class, its name and the property (exit 2), never skipped."""
    path = tmp_path / "refused.dss"
    path.write_text(_HEAD + lines + "solve\n")
    line_no = next(k for k, text in enumerate(path.read_text().splitlines(), 1) if f".{name} " in text)
    with pytest.raises(CaseError) as caught:
        solve_regulated(phase_circuit(read_dss(path))) if cls == "RegControl" else solve_dss(read_dss(path))
    error = caught.value
    assert (error.file, error.table, error.row, error.key) == (f"{path}:{line_no}", cls, name, key)
