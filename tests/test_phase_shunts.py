"""Capacitors, reactors and a load's impedance: Yprim against OpenDSS (wye, delta, one to three
phases, at f0 and off it), their rated reactive power as a closed form, d Yprim / d f."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from phase_dss import central_difference, dss_matrix, opendss_yprim, rel_diff

from mgflow.phase import (
    Capacitor,
    LoadConnection,
    LoadImpedance,
    Reactor,
    ReactorMatrix,
    ShuntConnection,
    capacitor_yprim,
    capacitor_yprim_dfreq,
    load_yprim,
    load_yprim_dfreq,
    reactor_matrix_yprim,
    reactor_matrix_yprim_dfreq,
    reactor_yprim,
    reactor_yprim_dfreq,
)

TOL = 1e-9
CIRCUIT = "new circuit.c basekv=12.47 bus1=src"
F_MULT = st.sampled_from([None, 2.0, 5.0, 0.5])


def _bus(n, conn):
    """Bus names with explicit nodes: a single-phase delta unit spans two conductors."""
    if conn == "delta" and n == 1:
        return "src.1.2"
    return "src." + ".".join(str(k + 1) for k in range(n))


@settings(max_examples=20, deadline=None)
@given(
    kvar=st.floats(10.0, 3000.0),
    kv=st.floats(0.2, 34.5),
    n=st.integers(1, 3),
    conn=st.sampled_from(list(ShuntConnection)),
    f_mult=F_MULT,
)
def test_capacitors_equal_opendss(kvar, kv, n, conn, f_mult):
    commands = [
        CIRCUIT,
        f"new capacitor.c1 bus1={_bus(n, conn.value)} phases={n} kvar={kvar!r} kv={kv!r} conn={conn.value}",
    ]
    f_hz = 60.0 * (f_mult or 1.0)
    theirs = opendss_yprim(commands, "capacitor.c1", None if f_mult is None else f_hz)
    assert rel_diff(capacitor_yprim(Capacitor(kvar, kv, n, conn), f_hz), theirs) < TOL


@pytest.mark.parametrize("f_hz", [60.0, 300.0])
def test_filter_capacitor_by_microfarads_equals_opendss(f_hz):
    commands = [CIRCUIT, "new capacitor.c1 bus1=src cuf=20 r=0.5 xl=3"]
    mine = capacitor_yprim(Capacitor(c_uf=20.0, r_ohm=0.5, xl_ohm=3.0), f_hz)
    assert rel_diff(mine, opendss_yprim(commands, "capacitor.c1", f_hz)) < TOL


@settings(max_examples=20, deadline=None)
@given(
    kvar=st.floats(10.0, 3000.0),
    kv=st.floats(0.2, 34.5),
    n=st.integers(1, 3),
    conn=st.sampled_from(list(ShuntConnection)),
    r=st.floats(0.0, 5.0),
    rp=st.sampled_from([None, 800.0, 5000.0]),
    f_mult=F_MULT,
)
def test_reactors_by_rating_equal_opendss(kvar, kv, n, conn, r, rp, f_mult):
    rp_text = "" if rp is None else f" rp={rp!r}"
    commands = [
        CIRCUIT,
        f"new reactor.r1 bus1={_bus(n, conn.value)} phases={n} kvar={kvar!r} kv={kv!r} conn={conn.value} "
        f"r={r!r}{rp_text}",
    ]
    f_hz = 60.0 * (f_mult or 1.0)
    theirs = opendss_yprim(commands, "reactor.r1", None if f_mult is None else f_hz)
    assert rel_diff(reactor_yprim(Reactor(kvar, kv, n, conn, r_ohm=r, rp_ohm=rp), f_hz), theirs) < TOL


@pytest.mark.parametrize("f_hz", [60.0, 120.0])
def test_series_reactor_by_ohms_equals_opendss(f_hz):
    theirs = opendss_yprim([CIRCUIT, "new reactor.r1 bus1=src bus2=b2 r=0.2 x=2"], "reactor.r1", f_hz)
    assert rel_diff(reactor_yprim(Reactor(r_ohm=0.2, x_ohm=2.0), f_hz), theirs) < TOL


REACTOR_R = np.array([[1.0, 0.2, 0.1], [0.2, 1.1, 0.2], [0.1, 0.2, 1.2]])
REACTOR_X = np.array([[5.0, 1.0, 0.8], [1.0, 5.5, 1.1], [0.8, 1.1, 6.0]])


@pytest.mark.parametrize("parallel", [False, True])
@pytest.mark.parametrize("f_hz", [60.0, 120.0, 50.0])
def test_reactor_by_matrices_equals_opendss(parallel, f_hz):
    commands = [
        CIRCUIT,
        f"new reactor.r1 bus1=src bus2=b2 rmatrix={dss_matrix(REACTOR_R)} xmatrix={dss_matrix(REACTOR_X)} "
        f"parallel={'yes' if parallel else 'no'}",
    ]
    mine = reactor_matrix_yprim(ReactorMatrix(REACTOR_R, REACTOR_X, parallel), f_hz)
    assert rel_diff(mine, opendss_yprim(commands, "reactor.r1", f_hz)) < TOL


@pytest.mark.parametrize("z2", [None, 0.6 + 2.5j])
@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("f_hz", [60.0, 120.0])
def test_reactor_by_sequence_impedances_equals_opendss(z2, n, f_hz):
    z2_text = "" if z2 is None else f" z2=[{z2.real!r}, {z2.imag!r}]"
    commands = [CIRCUIT, f"new reactor.r1 phases={n} bus1=src bus2=b2 z1=[0.5, 2] z0=[1, 5]{z2_text}"]
    mine = reactor_matrix_yprim(ReactorMatrix.from_sequence(0.5 + 2j, 1 + 5j, z2, n), f_hz)
    assert rel_diff(mine, opendss_yprim(commands, "reactor.r1", f_hz)) < TOL


def _three_phase_power(y, v_nodes):
    """Complex power drawn: sum of V conj(Y V)."""
    return complex(np.sum(v_nodes * np.conj(y @ v_nodes)))


def test_capacitor_and_reactor_deliver_their_rated_kvar_at_rated_voltage():
    v_ln = 12470.0 / math.sqrt(3.0) * np.exp(-2j * np.pi / 3 * np.arange(3))
    wye_nodes = np.concatenate([v_ln, np.zeros(3)])  # terminal 2 is the ground
    assert _three_phase_power(capacitor_yprim(Capacitor(600.0), 60.0), wye_nodes) == pytest.approx(-600e3j, rel=1e-12)
    assert _three_phase_power(reactor_yprim(Reactor(300.0), 60.0), wye_nodes) == pytest.approx(300e3j, rel=1e-12)
    delta = Capacitor(600.0, conn=ShuntConnection.DELTA)
    assert _three_phase_power(capacitor_yprim(delta, 60.0), v_ln) == pytest.approx(-600e3j, rel=1e-12)


@settings(max_examples=20, deadline=None)
@given(
    kw=st.floats(1.0, 2000.0),
    kvar=st.floats(-500.0, 1500.0),
    kv=st.floats(0.2, 34.5),
    n=st.integers(1, 3),
    conn=st.sampled_from(list(LoadConnection)),
    neutral=st.sampled_from([None, (0.0, 0.0), (3.0, 2.0)]),
    f_mult=F_MULT,
)
def test_load_impedances_equal_opendss(kw, kvar, kv, n, conn, neutral, f_mult):
    neutral_text = "" if neutral is None else f" rneut={neutral[0]!r} xneut={neutral[1]!r}"
    commands = [
        CIRCUIT,
        f"new load.l1 bus1={_bus(n, conn.value)} phases={n} kw={kw!r} kvar={kvar!r} kv={kv!r} conn={conn.value}"
        + neutral_text,
    ]
    rneut, xneut = (None, 0.0) if neutral is None else neutral
    f_hz = 60.0 * (f_mult or 1.0)
    theirs = opendss_yprim(commands, "load.l1", None if f_mult is None else f_hz)
    mine = load_yprim(LoadImpedance(kw, kvar, kv, n, conn, rneut, xneut), f_hz)
    if neutral == (0.0, 0.0) and conn is LoadConnection.WYE:
        # the solid ground's 1e6 S would hide the rest in a norm: compare it alone, then the rest
        assert abs(mine[-1, -1] - theirs[-1, -1]) < 1e-9 * abs(theirs[-1, -1])
        mine[-1, -1] = theirs[-1, -1] = 0.0
    assert rel_diff(mine, theirs) < TOL


def test_default_load_equals_opendss_with_its_7200_volt_base():
    theirs = opendss_yprim([CIRCUIT, "new load.l1 bus1=src"], "load.l1")
    assert rel_diff(load_yprim(LoadImpedance(kv=7.2 * math.sqrt(3.0)), 60.0), theirs) < TOL


@pytest.mark.parametrize("conn", list(LoadConnection))
def test_load_draws_its_rated_power_at_rated_voltage(conn):
    p = LoadImpedance(120.0, 45.0, 0.4, 3, conn)
    v_ln = 400.0 / math.sqrt(3.0) * np.exp(-2j * np.pi / 3 * np.arange(3))
    nodes = np.concatenate([v_ln, [0.0]]) if conn is LoadConnection.WYE else v_ln
    assert _three_phase_power(load_yprim(p, 60.0), nodes) == pytest.approx(120e3 + 45e3j, rel=1e-12)
    # off the base frequency its reactive part is an inductance: Q scales as 1/m, P stays
    assert _three_phase_power(load_yprim(p, 72.0), nodes) == pytest.approx(120e3 + 45e3j / 1.2, rel=1e-12)


DERIVATIVE_CASES = {
    "capacitor wye": (capacitor_yprim, capacitor_yprim_dfreq, Capacitor(600.0)),
    "capacitor filter": (capacitor_yprim, capacitor_yprim_dfreq, Capacitor(c_uf=20.0, r_ohm=0.5, xl_ohm=3.0)),
    "reactor delta": (reactor_yprim, reactor_yprim_dfreq, Reactor(300.0, conn=ShuntConnection.DELTA, r_ohm=1.0)),
    "reactor series matrix": (reactor_matrix_yprim, reactor_matrix_yprim_dfreq, ReactorMatrix(REACTOR_R, REACTOR_X)),
    "reactor parallel matrix": (
        reactor_matrix_yprim,
        reactor_matrix_yprim_dfreq,
        ReactorMatrix(REACTOR_R, REACTOR_X, parallel=True),
    ),
    "load wye": (load_yprim, load_yprim_dfreq, LoadImpedance(100.0, 40.0, rneut_ohm=3.0, xneut_ohm=2.0)),
    "load delta": (load_yprim, load_yprim_dfreq, LoadImpedance(100.0, 40.0, conn=LoadConnection.DELTA)),
}


@pytest.mark.parametrize("case", list(DERIVATIVE_CASES))
@pytest.mark.parametrize("f_hz", [60.0, 250.0])
def test_shunt_derivatives_in_frequency_against_a_central_difference(case, f_hz):
    yprim, dyprim, p = DERIVATIVE_CASES[case]
    fd = central_difference(lambda f: yprim(p, f), f_hz, 1e-4 * f_hz)
    assert rel_diff(dyprim(p, f_hz), fd) < 1e-7
