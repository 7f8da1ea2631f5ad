"""OpenDSS element forms read from a script, each against OpenDSS itself (dss-python): the Yprim
mgflow's mapping gives the element against OpenDSS's CktElement.Yprim, at the base frequency
and off it; its d Yprim / d f against a central difference; and a small circuit holding the
element solving to OpenDSS's node voltages.

Forms: capacitors by Cuf, CMatrix, R and XL, a tuning harmonic, multi-step banks (numsteps,
states, steps that differ); reactors by Z, LmH, RMatrix/XMatrix, with Rp; lines by LineSpacing and
wires; line geometries made ``like`` another.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from phase_dss import central_difference, dss_matrix, opendss_yprim
from unbalanced_opendss import opendss_solve, two_bus_script

from mgflow.dss import read_dss
from mgflow.phase import (
    Capacitor,
    LineGeometry,
    Reactor,
    ReactorMatrix,
    ShuntConnection,
    capacitor_yprim_dfreq,
    geometry_line_yprim_dfreq,
    reactor_matrix_yprim_dfreq,
    reactor_yprim_dfreq,
)
from mgflow.phase.shunts import (
    CapacitorBank,
    CapacitorMatrix,
    capacitor_bank_yprim_dfreq,
    capacitor_matrix_yprim_dfreq,
)
from mgflow.phase.transforms import CMatrix
from mgflow.unbalanced.build import branch_stamp
from mgflow.unbalanced.circuit import Branch
from mgflow.unbalanced.from_dss import phase_circuit, solve_dss
from mgflow.unbalanced.network import Nodes

TOL_REL = 1e-12  # of the largest entry of OpenDSS's Yprim
TOL_PU = 1e-9
# A delta filter is stamped through two inversions of the delta's nodal Y made invertible by a
# factor 1.000001 on its diagonal (Capacitor.pas): its eigenvalues are 3 y (twice) and 2e-6 y
# (the common mode), a conditioning of 1.5e6, and each of OpenDSS's and numpy's inversions, of
# each step, carries some ulps of it: bounded by 64 ulps (hypothesis found 1.06e-8 with 1e-8)
DELTA_FILTER_TOL = 64 * float(np.finfo(float).eps) * 3.0 / 2e-6
CIRCUIT = "new circuit.c basekv=12.47 bus1=src"
F_HZ = st.sampled_from([60.0, 120.0, 300.0, 50.0])


def _branch(commands: list[str], element: str, tmp_path: Path) -> Branch:
    path = tmp_path / "element.dss"
    path.write_text("clear\n" + "\n".join(commands) + "\n")
    circuit = phase_circuit(read_dss(path))
    return next(b for b in circuit.branches if b.name.lower() == element.lower())


def _yprim(branch: Branch, f_hz: float) -> CMatrix:
    return branch_stamp(branch, Nodes(), f_hz).yprim_s


_DFREQ = {
    Capacitor: capacitor_yprim_dfreq,
    CapacitorBank: capacitor_bank_yprim_dfreq,
    CapacitorMatrix: capacitor_matrix_yprim_dfreq,
    Reactor: reactor_yprim_dfreq,
    ReactorMatrix: reactor_matrix_yprim_dfreq,
    LineGeometry: geometry_line_yprim_dfreq,
}


def _dfreq(branch: Branch, f_hz: float) -> CMatrix:
    return _DFREQ[type(branch.model)](branch.model, f_hz)  # type: ignore[operator]


def _worst(mine: np.ndarray, theirs: np.ndarray) -> float:
    """max |mine - theirs| over the largest |entry| of theirs."""
    assert mine.shape == theirs.shape, (mine.shape, theirs.shape)
    return float(np.max(np.abs(mine - theirs)) / np.max(np.abs(theirs)))


def _check_yprim(element_line: str, element: str, f_hz: float, tmp_path: Path, tol: float = TOL_REL) -> Branch:
    """The element's Yprim from the mapping equals OpenDSS's at f (to ``tol`` of its largest entry)."""
    commands = [CIRCUIT, element_line]
    theirs = opendss_yprim(commands, element, None if f_hz == 60.0 else f_hz)
    branch = _branch(commands, element, tmp_path)
    worst = _worst(_yprim(branch, f_hz), theirs)
    assert worst <= tol, f"{element_line} at {f_hz} Hz: {worst:.3e}"
    return branch


def _numerical_dfreq(branch: Branch, f_hz: float) -> CMatrix:
    """d Yprim / d f by central differences with one Richardson step, at the step (1e-2 f down
    to 1e-5 f) where two successive estimates agree best: a tuned filter near its resonance
    needs a small step, a delta filter's ill-conditioned stamp a large one."""

    def richardson(h: float) -> CMatrix:
        fun = lambda f: _yprim(branch, f)  # noqa: E731
        return (4.0 * central_difference(fun, f_hz, h / 2.0) - central_difference(fun, f_hz, h)) / 3.0

    estimates = [richardson(f_hz * 10.0**-k) for k in range(2, 7)]
    gaps = [_worst(a, b) for a, b in itertools.pairwise(estimates)]
    return estimates[int(np.argmin(gaps))]


def _check_dfreq(branch: Branch, f_hz: float) -> None:
    model = branch.model
    steps = model.steps if isinstance(model, CapacitorBank) else (model,)
    delta_filter = any(
        isinstance(s, Capacitor) and s.conn is ShuntConnection.DELTA and s.r_ohm + abs(s.xl_ohm) > 0 for s in steps
    )
    # a delta filter's Yprim carries up to 2e-8 of round-off (DELTA_FILTER_TOL): its differences less
    tol = 1e-5 if delta_filter else 1e-7
    assert _worst(_dfreq(branch, f_hz), _numerical_dfreq(branch, f_hz)) < tol


def _power_flow_error_pu(element_lines: str, tmp_path: Path) -> float:
    """Worst node-voltage difference (p.u.) from OpenDSS of a source, a line, a load and the element(s)."""
    script = two_bus_script(element_lines)
    path = tmp_path / "circuit.dss"
    path.write_text(script)
    truth = opendss_solve(path, tmp_path / "run")
    v = solve_dss(read_dss(path), tol_pu=1e-12).voltages()
    assert set(v) == set(truth.voltages_v), "the node sets differ"
    return max(abs(v[k] - vt) / truth.base_v[k] for k, vt in truth.voltages_v.items())


# ---- capacitors -----------------------------------------------------------------------------------

_KVAR = st.floats(10.0, 3000.0)
_CUF = st.floats(0.5, 200.0)
_R = st.sampled_from([0.0, 0.3, 2.0])
_XL = st.sampled_from([0.0, 1.5, 12.0])


def _arr(values: list[float]) -> str:
    return "[" + " ".join(repr(v) for v in values) + "]"


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(1, 3),
    conn=st.sampled_from(["wye", "delta"]),
    steps=st.lists(st.tuples(_CUF, _R, _XL, st.sampled_from([1, 1, 0])), min_size=1, max_size=3),
    f_hz=F_HZ,
)
def test_capacitor_by_cuf_r_xl_per_step_equals_opendss(n, conn, steps, f_hz, tmp_path_factory):
    """Cuf, R and XL per step, wye (R + jXL in series with each unit) or delta (on each phase
    conductor of the delta's nodal Y, as Capacitor.pas does), the steps that are on summed."""
    cuf, r, xl, states = (list(x) for x in zip(*steps, strict=True))
    if not any(states):
        states[0] = 1
    bus = "src.1.2" if conn == "delta" and n == 1 else "src"
    line = (
        f"new capacitor.c1 bus1={bus} phases={n} conn={conn} kv=12.47 numsteps={len(steps)} cuf={_arr(cuf)} "
        f"r={_arr(r)} xl={_arr(xl)} states={_arr([float(s) for s in states])}"
    )
    tol = DELTA_FILTER_TOL if conn == "delta" and any(ri + xi > 0 for ri, xi in zip(r, xl, strict=True)) else TOL_REL
    branch = _check_yprim(line, "capacitor.c1", f_hz, tmp_path_factory.mktemp("c"), tol)
    _check_dfreq(branch, f_hz)


@settings(max_examples=20, deadline=None)
@given(
    n=st.integers(1, 3),
    kvar=st.lists(_KVAR, min_size=1, max_size=3),
    num_first=st.booleans(),
    r=_R,
    xl=_XL,
    f_hz=F_HZ,
)
def test_multistep_kvar_bank_equals_opendss(n, kvar, num_first, r, xl, f_hz, tmp_path_factory):
    """A kvar bank of steps that differ: OpenDSS 0.14 gives every step the capacitance of the first
    step's kvar; numsteps written after kvar splits the first kvar (and multiplies R, XL) instead."""
    steps = f"numsteps={len(kvar)}"
    body = f"kvar={_arr(kvar)} r={r!r} xl={xl!r}"
    line = f"new capacitor.c1 bus1=src phases={n} kv=12.47 " + (f"{steps} {body}" if num_first else f"{body} {steps}")
    branch = _check_yprim(line, "capacitor.c1", f_hz, tmp_path_factory.mktemp("c"))
    _check_dfreq(branch, f_hz)


@settings(max_examples=20, deadline=None)
@given(
    n=st.integers(1, 3),
    spec=st.sampled_from(["kvar=900", "cuf=[20 35]", "kvar=[300 300]"]),
    # tuned off the test frequencies: at its resonance a filter's Yprim is 1 / R, the difference
    # of XL and Xc (each 1000 R) and their round-off
    harm=st.lists(st.sampled_from([0.0, 4.7, 7.0, 11.0]), min_size=2, max_size=2),
    r=st.sampled_from([None, 0.0, 0.4]),
    f_hz=F_HZ,
)
def test_capacitor_tuned_by_harmonic_equals_opendss(n, spec, harm, r, f_hz, tmp_path_factory):
    """``harm``: each step's XL tunes it to that harmonic (XL = Xc / h^2 at the base frequency),
    R = XL / 1000 where R is zero; harmonic 0 is no filter."""
    r_text = "" if r is None else f" r={r!r}"
    line = f"new capacitor.c1 bus1=src phases={n} kv=12.47 numsteps=2 {spec} harm={_arr(harm)}{r_text}"
    branch = _check_yprim(line, "capacitor.c1", f_hz, tmp_path_factory.mktemp("c"))
    _check_dfreq(branch, f_hz)


@pytest.mark.parametrize(
    "line",
    [
        "new capacitor.c1 bus1=src kvar=600 xl=3",  # R = XL / 1000 put in by XL
        "new capacitor.c1 bus1=src kvar=600 xl=3 r=0",  # R written after XL stays zero
        "new capacitor.c1 bus1=src kvar=[100 200]",  # one step: the arrays' first value
        "new capacitor.c1 bus1=src numsteps=3 cuf=[1 2]",  # the missing step's Cuf is zero
        "new capacitor.c1 bus1=src numsteps=3 states=[0 1]",  # the missing state is off
        "new capacitor.c1 bus1=src r=1 xl=3 numsteps=3",
        "new capacitor.c1 bus1=src kvar=600 xl=3 harm=5",  # the harmonic, set last, sets XL
        "new capacitor.c1 bus1=src kvar=600 harm=5 xl=3",  # XL, set last, wins
        "new capacitor.c1 bus1=src phases=2 conn=delta kvar=600 xl=3",
        "new capacitor.c1 bus1=src numsteps=3 cmatrix=[10 | -1 10 | -0.5 -1 10] states=[1 0 1]",
        "new capacitor.c1 bus1=src phases=3 conn=delta numsteps=3 kvar=[300 300 300] states=[1 0 1] r=0.5 xl=2",
    ],
)
@pytest.mark.parametrize("f_hz", [60.0, 180.0])
def test_capacitor_property_orders_equal_opendss(line, f_hz, tmp_path):
    tol = DELTA_FILTER_TOL if "delta" in line else TOL_REL
    _check_dfreq(_check_yprim(line, "capacitor.c1", f_hz, tmp_path, tol), f_hz)


@settings(max_examples=20, deadline=None)
@given(
    n=st.integers(1, 3),
    self_uf=st.floats(1.0, 50.0),
    mutual=st.floats(-0.3, 0.3),
    steps=st.integers(1, 3),
    f_hz=F_HZ,
)
def test_capacitor_by_cmatrix_equals_opendss(n, self_uf, mutual, steps, f_hz, tmp_path_factory):
    """A nodal C matrix (microfarads) between the two terminals, once per step that is on."""
    c = np.full((n, n), mutual * self_uf) + np.eye(n) * self_uf * (1.0 - mutual)
    line = f"new capacitor.c1 bus1=src phases={n} numsteps={steps} cmatrix={dss_matrix(c)}"
    branch = _check_yprim(line, "capacitor.c1", f_hz, tmp_path_factory.mktemp("c"))
    _check_dfreq(branch, f_hz)


@pytest.mark.parametrize(
    "element",
    [
        "new capacitor.c1 bus1=b2 numsteps=2 cuf=[8 12] r=[0.5 0.2] xl=[4 2]",
        "new capacitor.c1 bus1=b2 numsteps=3 kvar=[600 300 300] states=[1 0 1]",
        "new capacitor.c1 bus1=b2 kvar=900 harm=4.7",
        "new capacitor.c1 bus1=b2 conn=delta kvar=900 r=0.5 xl=3",
        "new capacitor.c1 bus1=b2 cmatrix=[10 | -1 10 | -0.5 -1 10]",
        "new capacitor.c1 bus1=b2 bus2=b3 cuf=[30] xl=[2]\nnew load.l3 bus1=b3 kw=500 kvar=100 kv=12.47 model=2",
    ],
)
def test_capacitor_forms_solve_to_opendss(element, tmp_path):
    assert _power_flow_error_pu(element, tmp_path) <= TOL_PU


# ---- reactors -------------------------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(1, 3),
    conn=st.sampled_from(["wye", "delta"]),
    form=st.sampled_from(["z=[1.5 7]", "lmh=12", "x=4 lmh=12", "lmh=12 x=4", "z=[1 5] r=2", "r=2 z=[1 5]"]),
    rp=st.sampled_from([None, 900.0]),
    f_hz=F_HZ,
)
def test_reactor_by_z_or_lmh_equals_opendss(n, conn, form, rp, f_hz, tmp_path_factory):
    """Z writes R and X, R and X each their part, LmH X = 2 pi f_base L: the last written wins."""
    bus = "src.1.2" if conn == "delta" and n == 1 else "src"
    rp_text = "" if rp is None else f" rp={rp!r}"
    line = f"new reactor.x1 bus1={bus} phases={n} conn={conn} {form}{rp_text}"
    branch = _check_yprim(line, "reactor.x1", f_hz, tmp_path_factory.mktemp("x"))
    _check_dfreq(branch, f_hz)


@settings(max_examples=20, deadline=None)
@given(
    n=st.integers(1, 3),
    parallel=st.booleans(),
    r_self=st.floats(0.2, 5.0),
    x_self=st.floats(1.0, 30.0),
    coupling=st.floats(0.0, 0.3),
    f_hz=F_HZ,
)
def test_reactor_by_matrices_from_a_script_equals_opendss(
    n, parallel, r_self, x_self, coupling, f_hz, tmp_path_factory
):
    r = np.full((n, n), coupling * r_self) + np.eye(n) * r_self * (1.0 - coupling)
    x = np.full((n, n), coupling * x_self) + np.eye(n) * x_self * (1.0 - coupling)
    line = (
        f"new reactor.x1 bus1=src bus2=b2 phases={n} rmatrix={dss_matrix(r)} xmatrix={dss_matrix(x)} "
        f"parallel={'yes' if parallel else 'no'}"
    )
    branch = _check_yprim(line, "reactor.x1", f_hz, tmp_path_factory.mktemp("x"))
    _check_dfreq(branch, f_hz)


@pytest.mark.parametrize(
    "line",
    [
        "new reactor.x1 bus1=src",  # OpenDSS's default: 100 kvar
        "new reactor.x1 bus1=src kv=4.16",
        "new reactor.x1 bus1=src z=[1 5] kvar=300",  # kvar set last: X from it, R from Z
        "new reactor.x1 bus1=src kvar=300 z=[1 5]",
        "new reactor.x1 bus1=src z0=[1 2]",  # Z0 alone leaves the rating form
        "new reactor.x1 bus1=src z1=[1 2] z0=[3 9]",
    ],
)
def test_reactor_property_orders_equal_opendss(line, tmp_path):
    _check_yprim(line, "reactor.x1", 60.0, tmp_path)


@pytest.mark.parametrize(
    "element",
    [
        "new reactor.x1 bus1=b2 lmh=900 r=2",
        "new reactor.x1 bus1=b2 bus2=b3 z=[0.5 3]\nnew load.l3 bus1=b3 kw=500 kvar=100 kv=12.47",
        "new reactor.x1 bus1=b2 bus2=b3 rmatrix=[0.5 | 0.1 0.5 | 0.1 0.1 0.5] xmatrix=[3 | 1 3 | 1 1 3]\n"
        "new load.l3 bus1=b3 kw=500 kvar=100 kv=12.47",
    ],
)
def test_reactor_forms_solve_to_opendss(element, tmp_path):
    assert _power_flow_error_pu(element, tmp_path) <= TOL_PU


# ---- lines by spacing and wires -------------------------------------------------------------------

_WIRES = (
    "new wiredata.ph runits=mi rac=0.306 gmrunits=ft gmrac=0.0244 radunits=in diam=0.721",
    "new wiredata.nt rdc=0.5 runits=km gmrunits=cm radius=0.4 radunits=cm",
)


_PRIMER = (
    "new linegeometry.g0 nconds=1 nphases=1 cond=1 wire=ph units=m x=0 h=9",
    "new line.primer bus1=src.1 bus2=pr.1 geometry=g0 length=10 units=m",
)


@settings(max_examples=25, deadline=None)
@given(
    n_phases=st.integers(1, 3),
    neutrals=st.integers(0, 2),
    spread=st.floats(0.5, 3.0),
    height=st.floats(6.0, 15.0),
    units=st.sampled_from(["ft", "m", None]),
    length=st.sampled_from(["length=0.4 units=km", "length=1500 units=ft", "length=300"]),
    model=st.sampled_from(["carson", "fullcarson", "deri"]),
    f_hz=F_HZ,
)
def test_line_by_spacing_and_wires_equals_opendss(
    n_phases, neutrals, spread, height, units, length, model, f_hz, tmp_path_factory
):
    """The spacing's positions (its units; feet unless written) with the line's wires, the
    conductors beyond the phases always Kron-reduced, under each earth model.

    OpenDSS 0.14 computes a line by spacing under the earth model the line computed before it
    left active (FMakeZFromSpacing sets the line's own only after): a line by geometry with the
    same model, computed first, makes that the line's own, as mgflow maps it."""
    n = n_phases + neutrals
    x = [spread * (k - n / 2.0) for k in range(n)]
    h = [height - (0.0 if k < n_phases else 1.0 + 0.5 * k) for k in range(n)]  # neutrals lower, above 3 m
    units_text = "" if units is None else f" units={units}"
    wires = " ".join(["ph"] * n_phases + ["nt"] * neutrals)
    commands = [
        CIRCUIT,
        f"set earthmodel={model}",
        *_WIRES,
        *_PRIMER,
        f"new linespacing.s1 nconds={n} nphases={n_phases}{units_text} x={_arr(x)} h={_arr(h)}",
        f"new line.l1 bus1=src bus2=b2 spacing=s1 wires=[{wires}] {length}",
    ]
    theirs = opendss_yprim(commands, "line.l1", None if f_hz == 60.0 else f_hz)
    branch = _branch(commands, "line.l1", tmp_path_factory.mktemp("s"))
    assert _worst(_yprim(branch, f_hz), theirs) <= TOL_REL
    _check_dfreq(branch, f_hz)


def test_spacing_units_written_before_nconds_are_reset_to_feet(tmp_path):
    commands = [
        CIRCUIT,
        *_WIRES,
        *_PRIMER,
        "new linespacing.s1 units=m nconds=3 nphases=3 x=[-1 0 1] h=[9 9 9]",
        "new line.l1 bus1=src bus2=b2 spacing=s1 wires=[ph ph ph] length=1 units=km",
    ]
    theirs = opendss_yprim(commands, "line.l1")
    assert _worst(_yprim(_branch(commands, "line.l1", tmp_path), 60.0), theirs) <= TOL_REL


@pytest.mark.parametrize(
    "lines",
    [
        # a three-phase line by spacing, its neutral reduced, feeding the load's bus
        "new linespacing.s1 nconds=4 nphases=3 units=ft x=[-4 -1.5 3 0] h=[28 28 28 24]\n"
        "new line.l2 bus1=b2 bus2=b3 spacing=s1 wires=[ph ph ph nt] length=2 units=km\n"
        "new load.l3 bus1=b3 kw=800 kvar=300 kv=12.47",
        # a single-phase lateral by spacing
        "new linespacing.s2 nconds=2 nphases=1 units=m x=[0 0.5] h=[9 7]\n"
        "new line.l2 bus1=b2.2 bus2=b3.2 spacing=s2 wires=[ph nt] length=800 units=m\n"
        "new load.l3 bus1=b3.2 phases=1 kw=150 kvar=50 kv=7.2",
        # a geometry keeping its neutral, buses written without nodes: the neutral is node 4
        "new linegeometry.g4 nconds=4 nphases=3 reduce=no\n"
        "~ cond=1 wire=ph units=ft x=-4 h=28\n~ cond=2 wire=ph units=ft x=-1.5 h=28\n"
        "~ cond=3 wire=ph units=ft x=3 h=28\n~ cond=4 wire=nt units=ft x=0 h=24\n"
        "new line.l2 bus1=b2 bus2=b3 geometry=g4 length=1 units=km\n"
        "new load.l3 bus1=b3 kw=800 kvar=300 kv=12.47",
    ],
)
def test_lines_by_spacing_solve_to_opendss(lines, tmp_path):
    assert _power_flow_error_pu("\n".join(_WIRES) + "\n" + lines, tmp_path) <= TOL_PU


# ---- line geometries made like another ------------------------------------------------------------

_KEPT = (
    "new linegeometry.kept nconds=4 nphases=3 reduce=no",
    "~ cond=1 wire=ph units=ft x=-4 h=28",
    "~ cond=2 wire=ph units=ft x=-1.5 h=28",
    "~ cond=3 wire=ph units=ft x=3 h=28",
    "~ cond=4 wire=nt units=m x=0 h=7.3",
)


@pytest.mark.parametrize("model", ["carson", "deri"])
@pytest.mark.parametrize("f_hz", [60.0, 150.0])
def test_geometry_like_another_reduced_with_a_conductor_after_equals_opendss(model, f_hz, tmp_path):
    """``like=`` then ``reduce=yes`` and a conductor written after the like: OpenDSS recomputes
    the constants (DataChanged), reduced, under the line's earth model."""
    commands = [
        CIRCUIT,
        *_WIRES,
        *_KEPT,
        "new linegeometry.b like=kept reduce=yes cond=4 wire=nt units=ft x=0 h=24",
        f"new line.l1 bus1=src bus2=b2 geometry=b length=1 units=km earthmodel={model}",
    ]
    theirs = opendss_yprim(commands, "line.l1", None if f_hz == 60.0 else f_hz)
    branch = _branch(commands, "line.l1", tmp_path)
    assert _worst(_yprim(branch, f_hz), theirs) <= TOL_REL


def test_geometry_like_another_solves_to_opendss(tmp_path):
    """A geometry ``like`` another, as it is (OpenDSS computes its constants at the like, under
    the earth model then active: Deri in a fresh engine, the line's own here)."""
    lines = "\n".join(
        [
            *_WIRES,
            *_KEPT,
            "new linegeometry.b like=kept",
            "new line.l2 bus1=b2.1.2.3.4 bus2=b3.1.2.3.4 geometry=b length=1 units=km",
            "new load.l3 bus1=b3.1.2.3.4 kw=800 kvar=300 kv=12.47",
            "new reactor.gn bus1=b3.4 phases=1 x=0.5 r=0.1",
        ]
    )
    assert _power_flow_error_pu(lines, tmp_path) <= TOL_PU


@pytest.mark.parametrize(
    "lines",
    [
        # Set EarthModel sets the model new lines take, not the active one: the first line by
        # spacing is computed under Deri, the second under the first's Carson
        "set earthmodel=carson\n"
        "new linespacing.s1 nconds=4 nphases=3 units=ft x=[-4 -1.5 3 0] h=[28 28 28 24]\n"
        "new line.l2 bus1=b2 bus2=b3 spacing=s1 wires=[ph ph ph nt] length=3 units=km\n"
        "new line.l3 bus1=b3 bus2=b4 spacing=s1 wires=[ph ph ph nt] length=3 units=km\n"
        "new load.l4 bus1=b4 kw=800 kvar=300 kv=12.47",
        # a geometry shared by lines of two earth models is computed once, under the first's
        "new linegeometry.g3 nconds=4 nphases=3 reduce=yes\n"
        "~ cond=1 wire=ph units=ft x=-4 h=28\n~ cond=2 wire=ph units=ft x=-1.5 h=28\n"
        "~ cond=3 wire=ph units=ft x=3 h=28\n~ cond=4 wire=nt units=ft x=0 h=24\n"
        "new line.l2 bus1=b2 bus2=b3 geometry=g3 length=3 units=km earthmodel=fullcarson\n"
        "new line.l3 bus1=b3 bus2=b4 geometry=g3 length=3 units=km earthmodel=deri\n"
        "new load.l4 bus1=b4 kw=800 kvar=300 kv=12.47",
    ],
)
def test_earth_models_as_opendss_computes_them_solve_to_opendss(lines, tmp_path):
    """OpenDSS 0.14 caches line constants: a line by spacing takes the earth model active before
    it, a geometry keeps the model of the first line that asked for it (``earth_model_computed``)."""
    assert _power_flow_error_pu("\n".join(_WIRES) + "\n" + lines, tmp_path) <= TOL_PU
