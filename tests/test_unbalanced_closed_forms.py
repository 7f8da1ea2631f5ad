"""The phase-coordinate power flow against closed forms written here, by symmetrical
components and the ideal transformer's current ratio (issue 23, section 4)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mgflow.dss import read_dss
from mgflow.unbalanced.build import NetworkSolution
from mgflow.unbalanced.from_dss import solve_dss

A = np.exp(2j * math.pi / 3)


def _solved(script: str, tmp_path: Path) -> NetworkSolution:
    path = tmp_path / "case.dss"
    path.write_text(script)
    return solve_dss(read_dss(path), tol_pu=1e-12)


def _terminal_currents_a(sol: NetworkSolution, name: str) -> np.ndarray:
    """The currents into each conductor of the named branch's terminals, I = Yprim V."""
    k = next(i for i, b in enumerate(sol.network.circuit.branches) if b.name.lower() == name.lower())
    stamp = sol.network.stamps[k]
    nodes = np.asarray(stamp.nodes)
    v = np.where(nodes < 0, 0.0, sol.solution.v[np.maximum(nodes, 0)])
    return np.asarray(stamp.yprim_s @ v)


@given(
    z1=st.tuples(st.floats(0.05, 2.0), st.floats(0.1, 5.0)),
    z0=st.tuples(st.floats(0.1, 5.0), st.floats(0.3, 15.0)),
    load_kw=st.floats(50.0, 3000.0),
    pf=st.floats(0.7, 1.0),
)
def test_a_single_phase_load_at_the_end_of_a_sequence_line_is_the_symmetrical_component_solution(
    z1: tuple[float, float],
    z0: tuple[float, float],
    load_kw: float,
    pf: float,
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    """A source (Z1, Z0 in ohm) and a line (Z1, Z0 per unit length, length 2, no shunt) feed a
    constant-impedance load from phase a to earth: the sequence networks in series,
    I0 = I1 = I2 = E / (Z1 + Z2 + Z0 + 3 Z_L), and V_abc at the load from V1 = E - Z1 I1,
    V2 = -Z2 I2, V0 = -Z0 I0 (Z2 = Z1 for both)."""
    zs1, zs0 = complex(0.5, 2.0), complex(1.0, 4.0)
    kvar = load_kw * math.tan(math.acos(pf))
    script = (
        "clear\nnew circuit.c basekv=12.47 pu=1.0 angle=0 r1=0.5 x1=2 r0=1 x0=4\n"
        f"new line.l1 bus1=sourcebus bus2=b2 r1={z1[0]} x1={z1[1]} r0={z0[0]} x0={z0[1]} c1=0 c0=0 length=2\n"
        f"new load.ld bus1=b2.1 phases=1 kv=7.2 kw={load_kw} kvar={kvar} model=2\n"
        "set voltagebases=[12.47]\ncalcvoltagebases\nsolve\n"
    )
    sol = _solved(script, tmp_path_factory.mktemp("seq"))
    e = 12.47e3 / math.sqrt(3)
    z_load = 7.2e3**2 / complex(load_kw * 1e3, -kvar * 1e3)
    zt1 = zs1 + 2 * complex(*z1)
    zt0 = zs0 + 2 * complex(*z0)
    i_seq = e / (2 * zt1 + zt0 + 3 * z_load)
    v012 = np.array([-zt0 * i_seq, e - zt1 * i_seq, -zt1 * i_seq])
    v_abc = np.array([v012.sum(), v012[0] + A**2 * v012[1] + A * v012[2], v012[0] + A * v012[1] + A**2 * v012[2]])
    v = sol.voltages()
    mine = np.array([v["b2.1"], v["b2.2"], v["b2.3"]])
    assert np.max(np.abs(mine - v_abc)) <= 1e-9 * e
    assert abs(v["b2.1"] - i_seq * 3 * z_load) <= 1e-9 * e  # the load's own voltage: 3 I0 Z_L


@pytest.mark.parametrize("lead", ["ansi", "euro"])
def test_a_single_phase_load_behind_a_delta_wye_transformer_draws_no_zero_sequence(lead: str, tmp_path: Path) -> None:
    """A single-phase load on the grounded-wye side of a delta-wye transformer: the delta side's
    line currents sum to zero (no zero sequence passes), one of them is zero, and the other two
    are the load's current over the turns ratio kV_delta / (kV_wye / sqrt 3), equal and
    opposite, with no shunt branch in the transformer."""
    script = (
        "clear\nnew circuit.c basekv=12.47 pu=1.0 mvasc3=2000 mvasc1=2100\n"
        "new transformer.t phases=3 windings=2 buses=[sourcebus b2] conns=[delta wye] kvs=[12.47 0.48]"
        f" kvas=[500 500] xhl=2 %rs=[0.5 0.5] %imag=0 %noloadloss=0 ppm_antifloat=0 leadlag={lead}\n"
        "new load.ld bus1=b2.1 phases=1 kv=0.277 kw=100 kvar=30 model=1\n"
        "set voltagebases=[12.47 0.48]\ncalcvoltagebases\nsolve\n"
    )
    sol = _solved(script, tmp_path)
    currents = _terminal_currents_a(sol, "Transformer.t")
    primary, secondary = currents[:3], currents[4:7]  # each terminal: 3 phases and a neutral
    i_load = abs(secondary[0])
    assert i_load > 100.0  # the load is drawn
    assert abs(primary.sum()) <= 1e-9 * i_load
    ratio = 12.47 / (0.48 / math.sqrt(3))
    order = np.argsort(np.abs(primary))
    assert abs(primary[order[0]]) <= 1e-9 * i_load
    assert abs(primary[order[1]]) == pytest.approx(i_load / ratio, rel=1e-9)
    assert abs(primary[order[2]]) == pytest.approx(i_load / ratio, rel=1e-9)
    assert abs(secondary[1]) <= 1e-9 * i_load and abs(secondary[2]) <= 1e-9 * i_load
