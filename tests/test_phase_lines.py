"""Lines by phase matrices, sequence data, linecodes and switches: Yprim against OpenDSS at f0 and
off it (its earth-return law), the sequence closed form, and d Yprim / d f against a central difference."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from phase_dss import central_difference, dss_matrix, opendss_yprim, rel_diff

from mgflow.phase import (
    EarthReturn,
    LineMatrices,
    LineSequence,
    kron_line_matrices,
    line_yprim,
    line_yprim_dfreq,
    matrix_from_lower_triangle,
    sequence_impedances,
    sequence_line_matrices,
    switch_line_matrices,
)
from mgflow.phase.lines import NO_EARTH_CORRECTION as NO_EARTH
from mgflow.phase.lines import OPENDSS_RG_OHM_PER_UNIT, OPENDSS_XG_OHM_PER_UNIT

TOL = 1e-9
CIRCUIT = "new circuit.c basekv=12.47 bus1=src"
KM_PER_MILE = 1.609344


def _phase_matrices(rng, n):
    """A passive line's matrices: R and X symmetric, self terms dominant; C a Maxwell matrix."""

    def spd(scale, mutual):
        m = np.full((n, n), mutual * scale) + np.eye(n) * scale
        return m + np.diag(rng.uniform(0.0, 0.2, n)) * scale

    r = spd(rng.uniform(0.05, 0.6), rng.uniform(0.1, 0.4))
    x = spd(rng.uniform(0.3, 1.2), rng.uniform(0.2, 0.5))
    c_self = rng.uniform(5.0, 15.0)
    c = np.full((n, n), -c_self * rng.uniform(0.05, 0.3)) + np.eye(n) * c_self * 1.4
    return r, x, c


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 4),
    length_km=st.floats(0.01, 20.0),
    rg=st.floats(0.0, 0.2),
    xg=st.floats(0.0, 0.8),
    rho=st.floats(10.0, 1000.0),
    base_hz=st.sampled_from([50.0, 60.0]),
    f_mult=st.sampled_from([None, 2.0, 0.5, 5.0]),
)
def test_line_from_phase_matrices_equals_opendss(seed, n, length_km, rg, xg, rho, base_hz, f_mult):
    r, x, c = _phase_matrices(np.random.default_rng(seed), n)
    commands = [
        f"set defaultbasefrequency={base_hz}",
        CIRCUIT,
        f"new line.l1 bus1=src bus2=b2 phases={n} rmatrix={dss_matrix(r)} xmatrix={dss_matrix(x)} "
        f"cmatrix={dss_matrix(c)} length={length_km!r} units=km rg={rg!r} xg={xg!r} rho={rho!r}",
    ]
    f_hz = base_hz * (f_mult or 1.0)
    theirs = opendss_yprim(commands, "line.l1", None if f_mult is None else f_hz)
    mine = line_yprim(LineMatrices(r, x, c, length_km, base_hz, EarthReturn(rg, xg, rho)), f_hz)
    assert rel_diff(mine, theirs) < TOL


@pytest.mark.parametrize("f_hz", [60.0, 120.0, 300.0])
def test_linecode_in_miles_with_its_default_earth_terms_equals_opendss(f_hz):
    # OpenDSS applies its default Rg, Xg (0.01805, 0.155081) per unit of the linecode's length
    # unit, here per mile: the per-km model takes them divided by 1.609344.
    r, x, c = _phase_matrices(np.random.default_rng(7), 3)
    commands = [
        CIRCUIT,
        f"new linecode.lc nphases=3 rmatrix={dss_matrix(r)} xmatrix={dss_matrix(x)} cmatrix={dss_matrix(c)} units=mi",
        "new line.l1 bus1=src bus2=b2 linecode=lc length=2.5 units=km",
    ]
    earth = EarthReturn(OPENDSS_RG_OHM_PER_UNIT / KM_PER_MILE, OPENDSS_XG_OHM_PER_UNIT / KM_PER_MILE)
    mine = line_yprim(LineMatrices(r / KM_PER_MILE, x / KM_PER_MILE, c / KM_PER_MILE, 2.5, earth=earth), f_hz)
    assert rel_diff(mine, opendss_yprim(commands, "line.l1", f_hz)) < TOL


def test_linecode_impedance_at_2f0_follows_the_earth_return_law_closed_form():
    # R(2 f0) = R + Rg, X(2 f0) = 2 (X - Xg ln 2 / (2 ln(658.5 sqrt(rho / f0)))): one conductor
    r, x, rg, xg, rho = 0.3, 0.9, 0.06, 0.5, 100.0
    p = LineMatrices(np.array([[r]]), np.array([[x]]), np.zeros((1, 1)), 1.0, 60.0, EarthReturn(rg, xg, rho))
    z = 1.0 / line_yprim(p, 120.0)[0, 0]
    kxg = xg / np.log(658.5 * np.sqrt(rho / 60.0))
    assert abs(z - complex(r + rg, 2.0 * (x - 0.5 * kxg * np.log(2.0)))) < 1e-13


@settings(max_examples=15, deadline=None)
@given(
    r1=st.floats(0.01, 1.0),
    x1=st.floats(0.05, 2.0),
    r0=st.floats(0.01, 2.0),
    x0=st.floats(0.05, 5.0),
    c1=st.floats(0.0, 20.0),
    c0=st.floats(0.0, 15.0),
    n=st.integers(1, 3),
    length_km=st.floats(0.01, 10.0),
    f_mult=st.sampled_from([None, 2.0, 7.0]),
)
def test_line_from_sequence_data_equals_opendss(r1, x1, r0, x0, c1, c0, n, length_km, f_mult):
    commands = [
        CIRCUIT,
        f"new line.l1 bus1=src bus2=b2 phases={n} r1={r1!r} x1={x1!r} r0={r0!r} x0={x0!r} c1={c1!r} c0={c0!r} "
        f"length={length_km!r} units=km",
    ]
    # OpenDSS's default earth terms, per unit of the line's length unit (km here)
    earth = EarthReturn(OPENDSS_RG_OHM_PER_UNIT, OPENDSS_XG_OHM_PER_UNIT)
    s = LineSequence(r1, x1, r0, x0, c1, c0, length_km, n, earth=earth)
    f_hz = 60.0 * (f_mult or 1.0)
    theirs = opendss_yprim(commands, "line.l1", None if f_mult is None else f_hz)
    assert rel_diff(line_yprim(sequence_line_matrices(s), f_hz), theirs) < TOL


@pytest.mark.parametrize("f_hz", [60.0, 120.0])
def test_default_line_equals_opendss(f_hz):
    # OpenDSS's defaults are per kft; LineSequence() holds them per km
    theirs = opendss_yprim([CIRCUIT, "new line.l1 bus1=src bus2=b2"], "line.l1", f_hz)
    assert rel_diff(line_yprim(sequence_line_matrices(LineSequence()), f_hz), theirs) < TOL


@given(r1=st.floats(0.01, 1.0), x1=st.floats(0.05, 2.0), r0=st.floats(0.01, 2.0), x0=st.floats(0.05, 5.0))
def test_sequence_diagonalisation_of_the_line_gives_back_z1_z0(r1, x1, r0, x0):
    p = sequence_line_matrices(LineSequence(r1, x1, r0, x0, 0.0, 0.0, 1.0))
    z_seq = sequence_impedances(p.r_ohm_per_km + 1j * p.x_ohm_per_km)
    assert np.allclose(z_seq, np.diag([complex(r0, x0), complex(r1, x1), complex(r1, x1)]), atol=1e-13)


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("f_hz", [60.0, 120.0, 50.0])
def test_switch_line_equals_opendss(n, f_hz):
    theirs = opendss_yprim([CIRCUIT, f"new line.sw bus1=src bus2=b2 phases={n} switch=yes"], "line.sw", f_hz)
    assert rel_diff(line_yprim(switch_line_matrices(n), f_hz), theirs) < TOL


def test_matrix_from_lower_triangle_reads_opendss_order():
    assert matrix_from_lower_triangle([1, 2, 3, 4, 5, 6], 3).tolist() == [[1, 2, 4], [2, 3, 5], [4, 5, 6]]
    assert matrix_from_lower_triangle(range(9), 3).tolist() == [[0, 1, 2], [3, 4, 5], [6, 7, 8]]
    with pytest.raises(ValueError, match="needs 6 or 9"):
        matrix_from_lower_triangle([1, 2], 3)


@pytest.mark.parametrize("f_hz", [60.0, 13.0, 420.0])
@pytest.mark.parametrize("earth", [EarthReturn(), EarthReturn(0.0, 0.0)])
def test_line_derivative_in_frequency_against_a_central_difference(f_hz, earth):
    r, x, c = _phase_matrices(np.random.default_rng(11), 3)
    p = LineMatrices(r, x, c, 3.0, earth=earth)
    fd = central_difference(lambda f: line_yprim(p, f), f_hz, 1e-4 * f_hz)
    assert rel_diff(line_yprim_dfreq(p, f_hz), fd) < 1e-7


@pytest.mark.parametrize("neutral", [None, 2])
@pytest.mark.parametrize("f_hz", [60.0, 120.0])
def test_four_wire_linecode_kron_reduced_equals_opendss(neutral, f_hz):
    r, x, c = _phase_matrices(np.random.default_rng(5), 4)
    neutral_text = "" if neutral is None else f" neutral={neutral + 1}"
    commands = [
        CIRCUIT,
        f"new linecode.lc nphases=4 rmatrix={dss_matrix(r)} xmatrix={dss_matrix(x)} cmatrix={dss_matrix(c)} "
        f"units=km{neutral_text} kron=yes",
        "new line.l1 bus1=src bus2=b2 linecode=lc length=1.5 units=km",
    ]
    earth = EarthReturn(OPENDSS_RG_OHM_PER_UNIT, OPENDSS_XG_OHM_PER_UNIT)
    reduced = kron_line_matrices(LineMatrices(r, x, c, 1.5, earth=earth), neutral)
    assert reduced.n_conductors == 3
    assert rel_diff(line_yprim(reduced, f_hz), opendss_yprim(commands, "line.l1", f_hz)) < TOL


def test_kron_reduced_line_equals_the_four_wire_line_with_its_neutral_grounded_at_both_ends():
    r, x, c = _phase_matrices(np.random.default_rng(6), 4)
    full = line_yprim(LineMatrices(r, x, c, 2.0, earth=NO_EARTH), 60.0)
    reduced = line_yprim(kron_line_matrices(LineMatrices(r, x, c, 2.0, earth=NO_EARTH)), 60.0)
    phases = [0, 1, 2, 4, 5, 6]
    assert rel_diff(reduced, full[np.ix_(phases, phases)]) < 1e-12
