"""Lines by geometry and wire data: Yprim against OpenDSS per earth model, with and without the
neutrals reduced, at f0 and off it (earth terms recomputed); Kron against the node equations;
d Yprim / d f against a central difference."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from phase_dss import central_difference, opendss_yprim, rel_diff

from mgflow.phase import (
    ConcentricNeutral,
    EarthModel,
    LineGeometry,
    WireData,
    geometry_line_yprim,
    geometry_line_yprim_dfreq,
)

TOL = 1e-9
PHASE_WIRE = WireData(gmr_m=0.0081, radius_m=0.0107, rdc_ohm_per_km=0.19, rac_ohm_per_km=0.2)
NEUTRAL_WIRE = WireData(gmr_m=0.0043, radius_m=0.0056, rdc_ohm_per_km=0.59, rac_ohm_per_km=0.6)


def _wire_command(name, w):
    return (
        f"new wiredata.{name} gmrac={w.gmr_m!r} gmrunits=m radius={w.radius_m!r} radunits=m "
        f"rdc={w.rdc_ohm_per_km!r} rac={w.rac_ohm_per_km!r} runits=km"
    )


def _opendss(g, f_hz):
    conds = " ".join(
        f"cond={k + 1} wire={'wp' if k < g.n_phases else 'wn'} x={g.x_m[k]!r} h={g.h_m[k]!r} units=m"
        for k in range(len(g.wires))
    )
    commands = [
        "new circuit.c basekv=12.47 bus1=src",
        f"set earthmodel={g.earth_model.value}",
        _wire_command("wp", PHASE_WIRE),
        _wire_command("wn", NEUTRAL_WIRE),
        f"new linegeometry.g1 nconds={len(g.wires)} nphases={g.n_phases} "
        f"reduce={'yes' if g.kron_neutrals else 'no'} {conds}",
        f"new line.l1 bus1=src bus2=b2 geometry=g1 length={g.length_km!r} units=km rho={g.rho_ohm_m!r}",
    ]
    return opendss_yprim(commands, "line.l1", f_hz)


def _geometry(x, h, n_phases, length_km, rho, model, reduce):
    wires = tuple(PHASE_WIRE if k < n_phases else NEUTRAL_WIRE for k in range(len(x)))
    return LineGeometry(wires, tuple(x), tuple(h), n_phases, length_km, rho, model, reduce)


FOUR_WIRE = ((-1.2, 0.0, 1.3, 0.3), (10.0, 10.5, 10.0, 8.0))


@pytest.mark.parametrize("model", list(EarthModel))
@pytest.mark.parametrize("reduce", [True, False])
@pytest.mark.parametrize("f_hz", [60.0, 120.0, 30.0, 1500.0])
def test_four_wire_geometry_equals_opendss(model, reduce, f_hz):
    # 30 Hz and 1.5 kHz lie outside OpenDSS's 40 Hz - 1 kHz band (radius instead of GMR there)
    g = _geometry(*FOUR_WIRE, 3, 2.0, 120.0, model, reduce)
    assert rel_diff(geometry_line_yprim(g, f_hz), _opendss(g, f_hz)) < TOL


coordinate = st.floats(-3.0, 3.0)
height = st.floats(4.0, 15.0)


@settings(max_examples=12, deadline=None)
@given(
    x=st.lists(coordinate, min_size=2, max_size=5),
    h=st.lists(height, min_size=5, max_size=5),
    n_phases=st.integers(1, 3),
    length_km=st.floats(0.05, 5.0),
    rho=st.floats(10.0, 1000.0),
    model=st.sampled_from(list(EarthModel)),
    f_hz=st.sampled_from([60.0, 120.0, 180.0]),
)
def test_random_geometries_equal_opendss(x, h, n_phases, length_km, rho, model, f_hz):
    n = len(x)
    n_phases = min(n_phases, n - 1)
    # conductors spread apart so that none overlaps (OpenDSS refuses those)
    xs = [x[k] + 2.0 * k for k in range(n)]
    g = _geometry(xs, h[:n], n_phases, length_km, rho, model, True)
    assert rel_diff(geometry_line_yprim(g, f_hz), _opendss(g, f_hz)) < TOL


@pytest.mark.parametrize("model", list(EarthModel))
def test_kron_reduced_line_equals_the_full_line_with_its_neutral_grounded_at_both_ends(model):
    # Neutral voltage zero at both ends: the phase rows of the full line's node equations, restricted
    # to the phase voltages, are the reduced line's (block inverse: (Z^-1)_pp = (Z_pp - Z_pn Z_nn^-1 Z_np)^-1)
    full = geometry_line_yprim(_geometry(*FOUR_WIRE, 3, 2.0, 100.0, model, False), 60.0)
    reduced = geometry_line_yprim(_geometry(*FOUR_WIRE, 3, 2.0, 100.0, model, True), 60.0)
    phases = [0, 1, 2, 4, 5, 6]
    assert rel_diff(reduced, full[np.ix_(phases, phases)]) < 1e-12


@pytest.mark.parametrize("model", list(EarthModel))
@pytest.mark.parametrize("reduce", [True, False])
@pytest.mark.parametrize("f_hz", [60.0, 20.0, 2500.0])
def test_geometry_derivative_in_frequency_against_a_central_difference(model, reduce, f_hz):
    g = _geometry(*FOUR_WIRE, 3, 2.0, 100.0, model, reduce)
    fd = central_difference(lambda f: geometry_line_yprim(g, f), f_hz, 1e-5 * f_hz)
    assert rel_diff(geometry_line_yprim_dfreq(g, f_hz), fd) < 1e-7


def test_wire_data_completion_follows_opendss():
    w = WireData.completed(radius_m=0.01, rdc_ohm_per_km=0.3)
    assert w.gmr_m == pytest.approx(0.007788) and w.rac_ohm_per_km == pytest.approx(0.306)
    w = WireData.completed(gmr_m=0.007788, rac_ohm_per_km=0.306)
    assert w.radius_m == pytest.approx(0.01) and w.rdc_ohm_per_km == pytest.approx(0.3)
    with pytest.raises(ValueError, match="GMR or its radius"):
        WireData.completed(rdc_ohm_per_km=0.3)


@pytest.mark.parametrize("model", list(EarthModel))
@pytest.mark.parametrize("f_hz", [60.0, 120.0])
def test_spacing_and_wires_equal_opendss_and_reduce_their_neutrals(model, f_hz):
    # A line by LineSpacing + wires= is a geometry whose extra conductors OpenDSS always reduces
    g = _geometry(*FOUR_WIRE, 3, 2.0, 120.0, model, True)
    x, h = FOUR_WIRE
    commands = [
        "new circuit.c basekv=12.47 bus1=src",
        f"set earthmodel={model.value}",
        _wire_command("wp", PHASE_WIRE),
        _wire_command("wn", NEUTRAL_WIRE),
        f"new linespacing.s1 nconds=4 nphases=3 units=m x=[{' '.join(map(repr, x))}] h=[{' '.join(map(repr, h))}]",
        "new line.l1 bus1=src bus2=b2 spacing=s1 wires=[wp wp wp wn] length=2 units=km rho=120",
    ]
    assert rel_diff(geometry_line_yprim(g, f_hz), opendss_yprim(commands, "line.l1", f_hz)) < TOL


CABLE_CORE = WireData(gmr_m=0.004, radius_m=0.005, rdc_ohm_per_km=0.25, rac_ohm_per_km=0.26)
CABLE_NEUTRAL = ConcentricNeutral(
    k_strands=13,
    dia_strand_m=0.0016,
    gmr_strand_m=0.0006,
    r_strand_ohm_per_km=14.8,
    dia_cable_m=0.03,
    dia_ins_m=0.025,
    ins_layer_m=0.0055,
    eps_r=2.3,
)
CN_COMMAND = (
    "new cndata.cn1 runits=km rdc=0.25 rac=0.26 gmrac=0.004 gmrunits=m radius=0.005 radunits=m inslayer=0.0055 "
    "diains=0.025 diacable=0.03 k=13 diastrand=0.0016 gmrstrand=0.0006 rstrand=14.8 epsr=2.3"
)
CABLE_LAYOUTS = {
    "three cables and a bare neutral": ((-0.1, 0.0, 0.1, 0.3), (-1.0, -1.0, -1.0, -1.2), 3),
    "one cable and a bare neutral": ((0.0, 0.25), (-1.0, -1.1), 1),
}


def _cable_geometry(layout, model, reduce):
    x, h, n_phases = CABLE_LAYOUTS[layout]
    wires = (CABLE_CORE,) * n_phases + (NEUTRAL_WIRE,) * (len(x) - n_phases)
    return LineGeometry(wires, x, h, n_phases, 0.5, 100.0, model, reduce, (CABLE_NEUTRAL,) * n_phases)


@pytest.mark.parametrize("layout", list(CABLE_LAYOUTS))
@pytest.mark.parametrize("model", list(EarthModel))
@pytest.mark.parametrize("reduce", [True, False])
@pytest.mark.parametrize("f_hz", [60.0, 120.0, 1500.0])
def test_concentric_neutral_cables_equal_opendss(layout, model, reduce, f_hz):
    g = _cable_geometry(layout, model, reduce)
    conds = " ".join(
        f"cond={k + 1} {'cncable=cn1' if k < g.n_phases else 'wire=wn'} x={g.x_m[k]!r} h={g.h_m[k]!r} units=m"
        for k in range(len(g.wires))
    )
    commands = [
        "new circuit.c basekv=12.47 bus1=src",
        f"set earthmodel={model.value}",
        CN_COMMAND,
        _wire_command("wn", NEUTRAL_WIRE),
        f"new linegeometry.g1 nconds={len(g.wires)} nphases={g.n_phases} reduce={'yes' if reduce else 'no'} {conds}",
        "new line.l1 bus1=src bus2=b2 geometry=g1 length=0.5 units=km",
    ]
    assert rel_diff(geometry_line_yprim(g, f_hz), opendss_yprim(commands, "line.l1", f_hz)) < TOL


@pytest.mark.parametrize("model", list(EarthModel))
@pytest.mark.parametrize("f_hz", [60.0, 2500.0])
def test_cable_derivative_in_frequency_against_a_central_difference(model, f_hz):
    g = _cable_geometry("three cables and a bare neutral", model, True)
    fd = central_difference(lambda f: geometry_line_yprim(g, f), f_hz, 1e-5 * f_hz)
    assert rel_diff(geometry_line_yprim_dfreq(g, f_hz), fd) < 1e-7
