"""The Vsource's Thevenin impedance: Yprim against OpenDSS for its MVAsc, Isc and Z forms at f0 and
off it; its short-circuit currents as closed forms; d Yprim / d f."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from phase_dss import central_difference, opendss_yprim, rel_diff

from mgflow.phase import Vsource, sequence_impedances_ohm, vsource_emf, vsource_yprim, vsource_yprim_dfreq

TOL = 1e-9
F_MULT = st.sampled_from([None, 2.0, 5.0])


def _check(commands, v, f_mult, element="vsource.source"):
    f_hz = 60.0 * (f_mult or 1.0)
    theirs = opendss_yprim(commands, element, None if f_mult is None else f_hz)
    assert rel_diff(vsource_yprim(v, f_hz), theirs) < TOL


@settings(max_examples=15, deadline=None)
@given(
    kv=st.floats(0.4, 230.0),
    mvasc3=st.floats(5.0, 5000.0),
    ratio1=st.floats(0.6, 1.2),
    x1r1=st.floats(0.5, 20.0),
    x0r0=st.floats(0.5, 20.0),
    f_mult=F_MULT,
)
def test_mvasc_form_equals_opendss(kv, mvasc3, ratio1, x1r1, x0r0, f_mult):
    mvasc1 = mvasc3 * ratio1
    commands = [f"new circuit.c basekv={kv!r} bus1=src mvasc3={mvasc3!r} mvasc1={mvasc1!r} x1r1={x1r1!r} x0r0={x0r0!r}"]
    _check(commands, Vsource(basekv=kv, mvasc3=mvasc3, mvasc1=mvasc1, x1r1=x1r1, x0r0=x0r0), f_mult)


@settings(max_examples=10, deadline=None)
@given(kv=st.floats(0.4, 230.0), isc3=st.floats(500.0, 40000.0), ratio1=st.floats(0.6, 1.2), f_mult=F_MULT)
def test_isc_form_equals_opendss(kv, isc3, ratio1, f_mult):
    commands = [f"new circuit.c basekv={kv!r} bus1=src isc3={isc3!r} isc1={isc3 * ratio1!r}"]
    _check(commands, Vsource(basekv=kv, isc3_a=isc3, isc1_a=isc3 * ratio1), f_mult)


@settings(max_examples=10, deadline=None)
@given(
    z1=st.tuples(st.floats(0.01, 5.0), st.floats(0.05, 20.0)),
    z0=st.tuples(st.floats(0.01, 5.0), st.floats(0.05, 20.0)),
    z2=st.none() | st.tuples(st.floats(0.01, 5.0), st.floats(0.05, 20.0)),
    f_mult=F_MULT,
)
def test_z_form_equals_opendss(z1, z0, z2, f_mult):
    z2_text = "" if z2 is None else f" z2=[{z2[0]!r}, {z2[1]!r}]"
    commands = [f"new circuit.c basekv=12.47 bus1=src z1=[{z1[0]!r}, {z1[1]!r}] z0=[{z0[0]!r}, {z0[1]!r}]{z2_text}"]
    v = Vsource(basekv=12.47, z1_ohm=complex(*z1), z0_ohm=complex(*z0), z2_ohm=None if z2 is None else complex(*z2))
    _check(commands, v, f_mult)


@pytest.mark.parametrize("f_mult", [None, 2.0])
def test_per_unit_z_form_equals_opendss(f_mult):
    commands = ["new circuit.c basekv=12.47 bus1=src puz1=[0.01, 0.05] puz0=[0.02, 0.1] basemva=50"]
    _check(commands, Vsource(basekv=12.47, puz1=0.01 + 0.05j, puz0=0.02 + 0.1j, base_mva=50.0), f_mult)


@pytest.mark.parametrize("f_mult", [None, 2.0])
def test_defaults_and_a_single_phase_source_equal_opendss(f_mult):
    _check(["new circuit.c bus1=src"], Vsource(), f_mult)
    commands = [
        "new circuit.c basekv=12.47 bus1=src",
        "new vsource.v2 bus1=b9.1 phases=1 basekv=7.2 mvasc3=100 mvasc1=90",
    ]
    _check(commands, Vsource(basekv=7.2, n_phases=1, mvasc3=100.0, mvasc1=90.0), f_mult, "vsource.v2")


@settings(max_examples=30)
@given(
    kv=st.floats(0.4, 230.0),
    mvasc3=st.floats(5.0, 5000.0),
    ratio1=st.floats(0.6, 1.2),
    x1r1=st.floats(0.5, 20.0),
    x0r0=st.floats(0.5, 20.0),
)
def test_short_circuit_currents_are_the_specified_ones(kv, mvasc3, ratio1, x1r1, x0r0):
    v = Vsource(basekv=kv, mvasc3=mvasc3, mvasc1=mvasc3 * ratio1, x1r1=x1r1, x0r0=x0r0)
    z1, _, z0 = sequence_impedances_ohm(v)
    e = kv * 1000.0 / math.sqrt(3.0)
    assert abs(e / z1) == pytest.approx(mvasc3 * 1e6 / (math.sqrt(3.0) * kv * 1000.0), rel=1e-12)
    assert z1.imag / z1.real == pytest.approx(x1r1, rel=1e-12)
    assert z0.imag / z0.real == pytest.approx(x0r0, rel=1e-12)
    # a bolted phase-a fault to ground through the three sequence networks in series
    assert abs(3.0 * e / (2.0 * z1 + z0)) == pytest.approx(
        mvasc3 * ratio1 * 1e6 / (math.sqrt(3.0) * kv * 1000.0), rel=1e-9
    )
    # the same from the Yprim: phase a shorted, b and c open, terminal 2 grounded
    z_phase = np.linalg.inv(vsource_yprim(v, 60.0)[:3, :3])
    assert abs(e / z_phase[0, 0]) == pytest.approx(abs(3.0 * e / (2.0 * z1 + z0)), rel=1e-9)


def test_emf_is_positive_sequence_from_the_angle():
    emf = vsource_emf(Vsource(basekv=12.47, pu=1.05, angle_deg=30.0))
    expected = 1.05 * 12470.0 / math.sqrt(3.0) * np.exp(1j * np.deg2rad(30.0 - 120.0 * np.arange(3)))
    assert np.allclose(emf, expected, rtol=1e-14)
    assert vsource_emf(Vsource(basekv=7.2, n_phases=1)).tolist() == [7200.0 + 0j]


@pytest.mark.parametrize(
    "v", [Vsource(basekv=12.47), Vsource(basekv=12.47, z1_ohm=0.5 + 2j, z0_ohm=1 + 4j, z2_ohm=0.6 + 2.5j)]
)
@pytest.mark.parametrize("f_hz", [60.0, 180.0])
def test_vsource_derivative_in_frequency_against_a_central_difference(v, f_hz):
    fd = central_difference(lambda f: vsource_yprim(v, f), f_hz, 1e-4 * f_hz)
    assert rel_diff(vsource_yprim_dfreq(v, f_hz), fd) < 1e-7
