"""Transformers: Yprim against OpenDSS (2 and 3 windings, wye, grounded wye, delta, single-phase,
centre-tapped, taps, losses, lead/lag) at f0 and off it; closed forms (the delta-wye blocks zero
sequence, ANSI's 30 degree lag, the short-circuit impedance); d Yprim / d f."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from phase_dss import central_difference, opendss_yprim, rel_diff

from mgflow.phase import Transformer, Winding, WindingConnection, transformer_yprim, transformer_yprim_dfreq

TOL = 1e-9
CIRCUIT = "new circuit.c basekv=12.47 bus1=src"
W, D = WindingConnection.WYE, WindingConnection.DELTA


def _two_winding_command(t):
    w1, w2 = t.windings
    return (
        f"new transformer.t1 phases={t.n_phases} windings=2 buses=[src, b2] conns=[{w1.conn.value}, {w2.conn.value}] "
        f"kvs=[{w1.kv!r}, {w2.kv!r}] kvas=[{w1.kva!r}, {w2.kva!r}] %rs=[{w1.pct_r!r}, {w2.pct_r!r}] "
        f"taps=[{w1.tap_pu!r}, {w2.tap_pu!r}] xhl={t.xhl_pct!r} %noloadloss={t.pct_noloadloss!r} "
        f"%imag={t.pct_imag!r} ppm_antifloat={t.ppm_antifloat!r}"
    )


@settings(max_examples=25, deadline=None)
@given(
    c1=st.sampled_from([W, D]),
    c2=st.sampled_from([W, D]),
    kv1=st.floats(0.4, 138.0),
    kv2=st.floats(0.2, 69.0),
    kva=st.floats(10.0, 50000.0),
    r1=st.floats(0.05, 2.0),
    r2=st.floats(0.05, 2.0),
    tap1=st.floats(0.9, 1.1),
    tap2=st.floats(0.9, 1.1),
    xhl=st.floats(1.0, 15.0),
    noload=st.floats(0.0, 1.0),
    imag=st.floats(0.0, 5.0),
    ppm=st.sampled_from([0.0, 1.0, 5.0]),
    f_mult=st.sampled_from([None, 2.0, 5.0]),
)
def test_three_phase_two_winding_transformers_equal_opendss(
    c1, c2, kv1, kv2, kva, r1, r2, tap1, tap2, xhl, noload, imag, ppm, f_mult
):
    t = Transformer(
        (Winding(c1, kv1, kva, r1, tap1), Winding(c2, kv2, kva, r2, tap2)),
        xhl_pct=xhl,
        pct_noloadloss=noload,
        pct_imag=imag,
        ppm_antifloat=ppm,
    )
    f_hz = 60.0 * (f_mult or 1.0)
    theirs = opendss_yprim([CIRCUIT, _two_winding_command(t)], "transformer.t1", None if f_mult is None else f_hz)
    assert rel_diff(transformer_yprim(t, f_hz), theirs) < TOL


THREE_WINDING = Transformer(
    (
        Winding(W, 115.0, 20000.0, 0.3, rneut_ohm=1.5, xneut_ohm=4.0),
        Winding(W, 12.47, 15000.0, 0.4, 1.05, rneut_ohm=2.0, xneut_ohm=5.0),
        Winding(D, 4.16, 5000.0, 0.5, 0.975),
    ),
    xhl_pct=8.0,
    xht_pct=20.0,
    xlt_pct=12.0,
    pct_noloadloss=0.1,
    pct_imag=0.5,
    ppm_antifloat=2.0,
)
THREE_WINDING_COMMANDS = [
    "new transformer.t1 phases=3 windings=3 ppm_antifloat=2 xhl=8 xht=20 xlt=12 %imag=0.5 %noloadloss=0.1",
    "~ wdg=1 bus=src conn=wye kv=115 kva=20000 %r=0.3 rneut=1.5 xneut=4",
    "~ wdg=2 bus=b2 conn=wye kv=12.47 kva=15000 %r=0.4 tap=1.05 rneut=2 xneut=5",
    "~ wdg=3 bus=b3 conn=delta kv=4.16 kva=5000 %r=0.5 tap=0.975",
]
SINGLE_PHASE = Transformer(
    (Winding(W, 7.2, 50.0, 0.6), Winding(W, 0.24, 50.0, 0.7)), n_phases=1, xhl_pct=2.5, pct_noloadloss=0.3, pct_imag=1.0
)
SINGLE_PHASE_COMMANDS = [
    "new transformer.t1 phases=1 windings=2 buses=[src.1, b2.1] kvs=[7.2, 0.24] kvas=[50, 50] %rs=[0.6, 0.7] "
    "xhl=2.5 %noloadloss=0.3 %imag=1"
]
# the split-phase service transformer of the published feeders: two 120 V halves, centre tap grounded
CENTRE_TAPPED = Transformer(
    (Winding(W, 7.2, 50.0, 0.6), Winding(W, 0.12, 50.0, 1.2), Winding(W, 0.12, 50.0, 1.2)),
    n_phases=1,
    xhl_pct=2.04,
    xht_pct=2.04,
    xlt_pct=1.36,
)
CENTRE_TAPPED_COMMANDS = [
    "new transformer.t1 phases=1 windings=3 buses=[src.1, b2.1.0, b2.0.2] kvs=[7.2, 0.12, 0.12] kvas=[50, 50, 50] "
    "%rs=[0.6, 1.2, 1.2] xhl=2.04 xht=2.04 xlt=1.36"
]
EURO_DY = Transformer((Winding(D, 12.47, 500.0, 0.5), Winding(W, 4.16, 500.0, 0.6)), hv_leads_lv=True, xrconst=True)
EURO_DY_COMMANDS = [
    "new transformer.t1 phases=3 windings=2 buses=[src, b2] conns=[delta, wye] kvs=[12.47, 4.16] kvas=[500, 500] "
    "%rs=[0.5, 0.6] leadlag=euro xrconst=yes"
]
GROUNDED_WYE = Transformer((Winding(D, 12.47, 500.0, 0.5), Winding(W, 0.48, 500.0, 0.6, rneut_ohm=0.0)))
GROUNDED_WYE_COMMANDS = [
    "new transformer.t1 phases=3 windings=2 buses=[src, b2] conns=[delta, wye] kvs=[12.47, 0.48] kvas=[500, 500] "
    "%rs=[0.5, 0.6]",
    "~ wdg=2 rneut=0",
]
CASES = {
    "three-winding": (THREE_WINDING, THREE_WINDING_COMMANDS),
    "single-phase": (SINGLE_PHASE, SINGLE_PHASE_COMMANDS),
    "centre-tapped": (CENTRE_TAPPED, CENTRE_TAPPED_COMMANDS),
    "euro-xrconst": (EURO_DY, EURO_DY_COMMANDS),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("f_hz", [60.0, 120.0, 50.0])
def test_named_transformers_equal_opendss(case, f_hz):
    t, commands = CASES[case]
    assert rel_diff(transformer_yprim(t, f_hz), opendss_yprim([CIRCUIT, *commands], "transformer.t1", f_hz)) < TOL


def test_solidly_grounded_wye_equals_opendss():
    # The 1e6 S of a solid ground would hide the rest in a norm: compare it alone, then the rest
    theirs = opendss_yprim([CIRCUIT, *GROUNDED_WYE_COMMANDS], "transformer.t1")
    mine = transformer_yprim(GROUNDED_WYE, 60.0)
    neutral = 7  # terminal 2's fourth conductor
    assert abs(mine[neutral, neutral] - theirs[neutral, neutral]) < 1e-9 * abs(theirs[neutral, neutral])
    mine[neutral, neutral] = theirs[neutral, neutral] = 0.0
    assert rel_diff(mine, theirs) < TOL


def _open_circuit_secondary(t, v_primary):
    """Secondary phase voltages with no load and the wye neutrals at 0 V (grounded), lossless."""
    y = transformer_yprim(t, 60.0)
    nc = t.n_conductors
    hv = list(range(t.n_phases))
    lv = list(range(nc, nc + t.n_phases))
    return np.linalg.lstsq(y[np.ix_(lv, lv)], -y[np.ix_(lv, hv)] @ v_primary, rcond=None)[0]


@pytest.mark.parametrize(("c1", "c2"), [(W, D), (D, W)])
def test_low_voltage_side_lags_by_30_degrees_ansi(c1, c2):
    t = Transformer((Winding(c1, 12.47, 500.0, 0.5), Winding(c2, 4.16, 500.0, 0.6)), ppm_antifloat=0.0)
    v_hv = 12470.0 / np.sqrt(3.0) * np.exp(-2j * np.pi / 3 * np.arange(3))
    v_lv = _open_circuit_secondary(t, v_hv)
    ratio = (v_lv[0] - v_lv[1]) / (v_hv[0] - v_hv[1])  # line-line: a floating delta has no ground reference
    assert abs(ratio - 4.16 / 12.47 * np.exp(-1j * np.pi / 6)) < 1e-12


def test_delta_wye_blocks_zero_sequence():
    # without OpenDSS's anti-float admittance, which ties every winding end to ground by 1 ppm
    t = Transformer(
        (Winding(D, 12.47, 500.0, 0.5), Winding(W, 0.48, 500.0, 0.6)), pct_imag=2.0, pct_noloadloss=0.5, ppm_antifloat=0
    )
    y = transformer_yprim(t, 60.0)
    delta = [0, 1, 2]
    wye = [4, 5, 6, 7]  # phases then neutral
    zero_sequence_on_wye = np.array([1.0, 1.0, 1.0, 0.0])
    # a zero-sequence voltage on the wye side draws no current at the delta terminals ...
    assert np.abs(y[np.ix_(delta, wye)] @ zero_sequence_on_wye).max() < 1e-12 * np.abs(y).max()
    # ... and a zero-sequence voltage on the delta side moves nothing at all
    assert np.abs(y[:, delta] @ np.ones(3)).max() < 1e-12 * np.abs(y).max()


def test_short_circuit_impedance_is_the_sum_of_the_windings_r_and_xhl():
    # secondary shorted to its neutral (grounded), primary wye grounded: Z seen per phase on winding 1
    t = Transformer((Winding(W, 12.47, 500.0, 0.5), Winding(W, 4.16, 500.0, 0.6)), xhl_pct=6.0, ppm_antifloat=0.0)
    y = transformer_yprim(t, 60.0)
    z_base = 12.47**2 / 0.5
    z = 1.0 / y[0, 0]  # every other node at 0 V: the phase-a primary current per volt
    assert abs(z - complex(0.011, 0.06) * z_base) < 1e-10 * z_base


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("f_hz", [60.0, 130.0])
def test_transformer_derivative_in_frequency_against_a_central_difference(case, f_hz):
    t = CASES[case][0]
    fd = central_difference(lambda f: transformer_yprim(t, f), f_hz, 1e-4 * f_hz)
    assert rel_diff(transformer_yprim_dfreq(t, f_hz), fd) < 1e-7


@pytest.mark.parametrize(("c1", "c2"), [(W, W), (W, D), (D, W), (D, D)])
@pytest.mark.parametrize("f_hz", [60.0, 120.0])
def test_two_phase_transformers_equal_opendss(c1, c2, f_hz):
    # two phases: a wye's units to its neutral, a delta's an open delta (OpenDSS's 2-phase rotation)
    t = Transformer((Winding(c1, 12.47, 500.0, 0.5), Winding(c2, 4.16, 500.0, 0.6)), n_phases=2)
    command = (
        f"new transformer.t1 phases=2 windings=2 buses=[src.1.2, b2.1.2] conns=[{c1.value}, {c2.value}] "
        "kvs=[12.47, 4.16] kvas=[500, 500] %rs=[0.5, 0.6]"
    )
    assert rel_diff(transformer_yprim(t, f_hz), opendss_yprim([CIRCUIT, command], "transformer.t1", f_hz)) < TOL
