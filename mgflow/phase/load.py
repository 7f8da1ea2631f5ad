"""A load's linear (constant-impedance) Yprim, wye or delta (OpenDSS's Load.pas, CalcYPrimMatrix).

OpenDSS puts a load's admittance at its rated voltage, Yeq = (P - jQ) / V^2 per unit, into the
system Y matrix whatever its model (the nonlinear part is then a compensating injection); this is
that Yeq and also the whole law of a constant-impedance load (model 2). Off the base frequency
(outside a harmonics solution) its susceptance scales as 1/m, m = f / f_base: the reactive part
is taken as an inductance. A harmonics solution (``load_yprim_harmonic``) splits it instead: a part
%SeriesRL as a series R-L branch (its reactance as m, or puXharm with X/R = XRharm on the load's kVA,
a motor's), the rest as parallel R and L. A wye load has n + 1 conductors (its phases, then its neutral); a
delta load has n (n + 1 for one or two phases: a line-line load, an open delta).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from mgflow.phase.transforms import CMatrix, delta_stamp, unit_voltage_v

SOLID_NEUTRAL_S = 1.0e6  # OpenDSS's 1 micro-ohm for rneut = xneut = 0
OPEN_NEUTRAL_SCALE = 1.000001  # OpenDSS's nudge of a floating neutral's diagonal


class LoadConnection(enum.Enum):
    WYE = "wye"
    DELTA = "delta"


@dataclass(frozen=True)
class LoadImpedance:
    """A load's total P and Q at its rated voltage; OpenDSS's defaults (10 kW at pf 0.88, 12.47 kV).

    ``rneut_ohm`` None leaves a wye's neutral open (OpenDSS's rneut = -1); 0 with ``xneut_ohm`` 0
    grounds it solidly. ``pct_series_rl``, ``pu_xharm`` and ``xr_harm`` are OpenDSS's %SeriesRL,
    puXharm and XRharm: its harmonics-solution model (``load_yprim_harmonic``). OpenDSS's default kV
    is 12.47, but until ``kV`` is set its base voltage stays 7200 V: a reader passes kv = 7.2 sqrt 3
    for a load that does not set it.
    """

    kw: float = 10.0
    kvar: float = 10.0 * math.sqrt(1.0 / 0.88**2 - 1.0)
    kv: float = 12.47
    n_phases: int = 3
    conn: LoadConnection = LoadConnection.WYE
    rneut_ohm: float | None = None
    xneut_ohm: float = 0.0
    base_frequency_hz: float = 60.0
    pct_series_rl: float = 50.0
    pu_xharm: float = 0.0
    xr_harm: float = 6.0

    def unit_voltage_v(self) -> float:
        """Voltage across one unit: kV line-line for delta, kV/sqrt 3 for a 2- or 3-phase wye."""
        return unit_voltage_v(self.kv, self.n_phases, self.conn is LoadConnection.WYE)

    def yeq_s(self) -> complex:
        """Admittance of one unit at rated voltage and base frequency."""
        return complex(self.kw, -self.kvar) * 1000.0 / self.n_phases / self.unit_voltage_v() ** 2


def _neutral_s(p: LoadImpedance) -> complex:
    if p.rneut_ohm is None:
        return 0j
    if p.rneut_ohm == 0.0 and p.xneut_ohm == 0.0:
        return complex(SOLID_NEUTRAL_S)
    return 1.0 / complex(p.rneut_ohm, p.xneut_ohm)


def _stamp(p: LoadImpedance, y: complex, neutral_s: complex) -> CMatrix:
    n = p.n_phases
    if p.conn is LoadConnection.WYE:
        out = np.zeros((n + 1, n + 1), dtype=complex)
        for i in range(n):
            out[i, i] = y
            out[i, n] = out[n, i] = -y
        out[n, n] = n * y + neutral_s
        return out
    return delta_stamp(y, n)


def load_yprim(p: LoadImpedance, f_hz: float) -> CMatrix:
    """Yprim (S) of the load's impedance at f."""
    yeq = p.yeq_s()
    y = complex(yeq.real, yeq.imag * p.base_frequency_hz / f_hz)
    out = _stamp(p, y, _neutral_s(p))
    if p.conn is LoadConnection.WYE and p.rneut_ohm is None:
        out[-1, -1] *= OPEN_NEUTRAL_SCALE
    return out


def load_yprim_dfreq(p: LoadImpedance, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``load_yprim``."""
    dy = complex(0.0, -p.yeq_s().imag * p.base_frequency_hz / f_hz**2)
    out = _stamp(p, dy, 0j)
    if p.conn is LoadConnection.WYE and p.rneut_ohm is None:
        out[-1, -1] *= OPEN_NEUTRAL_SCALE
    return out


def _harmonic_unit(p: LoadImpedance, f_hz: float) -> tuple[complex, complex]:
    """One unit's admittance in a harmonics solution at f and its f-derivative."""
    m = f_hz / p.base_frequency_hz
    yeq = p.yeq_s()
    series_share = p.pct_series_rl / 100.0
    parallel = yeq * (1.0 - series_share)
    y = complex(parallel.real, parallel.imag / m)
    dy = complex(0.0, -parallel.imag / (m * m * p.base_frequency_hz))
    if series_share != 0.0:
        if p.pu_xharm > 0.0:
            kva = math.hypot(p.kw, p.kvar)
            x_ohm = p.kv**2 * 1000.0 / (kva * series_share) * p.pu_xharm
            z0 = complex(x_ohm / p.xr_harm, x_ohm)
        else:
            z0 = 1.0 / (yeq * series_share)
        z = complex(z0.real, z0.imag * m)
        y += 1.0 / z
        dy += -complex(0.0, z0.imag / p.base_frequency_hz) / z**2
    return y, dy


def load_yprim_harmonic(p: LoadImpedance, f_hz: float) -> CMatrix:
    """Yprim (S) of the load in a harmonics solution at f; at the base frequency, ``load_yprim``."""
    if f_hz == p.base_frequency_hz:
        return load_yprim(p, f_hz)
    out = _stamp(p, _harmonic_unit(p, f_hz)[0], _neutral_s(p))
    if p.conn is LoadConnection.WYE and p.rneut_ohm is None:
        out[-1, -1] *= OPEN_NEUTRAL_SCALE
    return out


def load_yprim_harmonic_dfreq(p: LoadImpedance, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``load_yprim_harmonic`` off the base frequency."""
    out = _stamp(p, _harmonic_unit(p, f_hz)[1], 0j)
    if p.conn is LoadConnection.WYE and p.rneut_ohm is None:
        out[-1, -1] *= OPEN_NEUTRAL_SCALE
    return out
