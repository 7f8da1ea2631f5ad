"""A harmonics solution rebuilds every Yprim at h f0: lines, geometries, transformers, capacitors and
the Vsource as at ``Set Frequency=``; loads by their harmonics model (%SeriesRL, puXharm). Against
OpenDSS's harmonics solution, and the harmonic load's d Yprim / d f."""

import math

import numpy as np
import pytest
from phase_dss import central_difference, opendss_yprim, rel_diff

from mgflow.phase import (
    Capacitor,
    EarthModel,
    EarthReturn,
    LineGeometry,
    LineSequence,
    LoadConnection,
    LoadImpedance,
    Transformer,
    Vsource,
    Winding,
    WindingConnection,
    WireData,
    capacitor_yprim,
    geometry_line_yprim,
    line_yprim,
    load_yprim,
    load_yprim_harmonic,
    load_yprim_harmonic_dfreq,
    sequence_line_matrices,
    transformer_yprim,
    vsource_yprim,
)
from mgflow.phase.lines import OPENDSS_RG_OHM_PER_UNIT, OPENDSS_XG_OHM_PER_UNIT

TOL = 1e-9
CIRCUIT = "new circuit.c basekv=12.47 bus1=src"
FEEDER = [
    CIRCUIT,
    "new wiredata.w1 gmrac=0.0081 gmrunits=m radius=0.0107 radunits=m rdc=0.19 rac=0.2 runits=km",
    "new linegeometry.g1 nconds=4 nphases=3 reduce=yes cond=1 wire=w1 x=-1.2 h=10 units=m cond=2 wire=w1 x=0 "
    "h=10.5 units=m cond=3 wire=w1 x=1.3 h=10 units=m cond=4 wire=w1 x=0.3 h=8 units=m",
    "new line.l1 bus1=src bus2=b2 r1=0.1 x1=0.3 r0=0.4 x0=1.0 c1=10 c0=5 length=2 units=km",
    "new line.g1 bus1=b2 bus2=b3 geometry=g1 length=1 units=km",
    "new transformer.t1 phases=3 windings=2 buses=[b3, b4] conns=[delta, wye] kvs=[12.47, 0.48] kvas=[500, 500] "
    "%rs=[0.5, 0.6] xhl=6 %imag=1",
    "new capacitor.c1 bus1=b2 kvar=600 kv=12.47",
    "new load.wye bus1=b4 kw=200 kvar=80 kv=0.48",
    "new load.motor bus1=b4 kw=150 kvar=90 kv=0.48 conn=delta %seriesrl=80 puxharm=0.2 xrharm=8",
    "new load.ld bus1=b2 kw=100 kvar=30 kv=12.47 conn=delta %seriesrl=0",
]
WIRE = WireData(0.0081, 0.0107, 0.19, 0.2)
OPENDSS_EARTH = EarthReturn(OPENDSS_RG_OHM_PER_UNIT, OPENDSS_XG_OHM_PER_UNIT)
LINE = sequence_line_matrices(LineSequence(0.1, 0.3, 0.4, 1.0, 10.0, 5.0, 2.0, earth=OPENDSS_EARTH))
GEOMETRY = LineGeometry(
    (WIRE,) * 4, (-1.2, 0.0, 1.3, 0.3), (10.0, 10.5, 10.0, 8.0), 3, 1.0, 100.0, EarthModel.DERI, True
)
TRANSFORMER = Transformer(
    (Winding(WindingConnection.DELTA, 12.47, 500.0, 0.5), Winding(WindingConnection.WYE, 0.48, 500.0, 0.6)),
    xhl_pct=6.0,
    pct_imag=1.0,
)
MOTOR = LoadImpedance(150.0, 90.0, 0.48, conn=LoadConnection.DELTA, pct_series_rl=80.0, pu_xharm=0.2, xr_harm=8.0)
DELTA_LOAD = LoadImpedance(100.0, 30.0, conn=LoadConnection.DELTA, pct_series_rl=0.0)
ELEMENTS = {
    "line.l1": lambda f: line_yprim(LINE, f),
    "line.g1": lambda f: geometry_line_yprim(GEOMETRY, f),
    "transformer.t1": lambda f: transformer_yprim(TRANSFORMER, f),
    "capacitor.c1": lambda f: capacitor_yprim(Capacitor(600.0), f),
    "vsource.source": lambda f: vsource_yprim(Vsource(basekv=12.47), f),
    "load.wye": lambda f: load_yprim_harmonic(LoadImpedance(200.0, 80.0, 0.48), f),
    "load.motor": lambda f: load_yprim_harmonic(MOTOR, f),
    "load.ld": lambda f: load_yprim_harmonic(DELTA_LOAD, f),
}


@pytest.mark.parametrize("element", list(ELEMENTS))
@pytest.mark.parametrize("harmonic", [2.0, 5.0, 11.0])
def test_harmonics_solution_yprims_equal_opendss(element, harmonic):
    theirs = opendss_yprim(FEEDER, element, harmonic=harmonic)
    assert rel_diff(ELEMENTS[element](60.0 * harmonic), theirs) < TOL


def test_harmonic_load_is_the_power_flow_one_at_the_fundamental():
    p = LoadImpedance(200.0, 80.0, 0.48)
    assert np.array_equal(load_yprim_harmonic(p, 60.0), load_yprim(p, 60.0))
    # half of it a series R-L branch: at f0 both halves draw half the rated power
    v = 480.0 / math.sqrt(3.0) * np.exp(-2j * np.pi / 3 * np.arange(3))
    nodes = np.concatenate([v, [0.0]])
    s = complex(np.sum(nodes * np.conj(load_yprim_harmonic(p, 60.0 + 1e-9) @ nodes)))
    assert s == pytest.approx(200e3 + 80e3j, rel=1e-8)


@pytest.mark.parametrize("p", [LoadImpedance(200.0, 80.0, 0.48), MOTOR])
@pytest.mark.parametrize("f_hz", [120.0, 660.0])
def test_harmonic_load_derivative_against_a_central_difference(p, f_hz):
    fd = central_difference(lambda f: load_yprim_harmonic(p, f), f_hz, 1e-4 * f_hz)
    assert rel_diff(load_yprim_harmonic_dfreq(p, f_hz), fd) < 1e-7
