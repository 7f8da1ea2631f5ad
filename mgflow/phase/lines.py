"""Lines from phase matrices, from sequence data and switches, with OpenDSS's earth-return law.

A line's series impedance and shunt capacitance are given per km at the base frequency. At
another frequency f OpenDSS (Line.pas, CalcYPrim) corrects them with the earth-return terms of
Carson's approximation: with m = f / f_base,

    R(f) = R + Rg (m - 1),     X(f) = (X - Xg' ln(m) / 2) m,     Xg' = Xg / ln(658.5 sqrt(rho / f_base)),

that is the earth's resistance pi^2 f 1e-4 grows with f and the earth-return depth shrinks as
1/sqrt(f); the capacitive susceptance grows as m. Rg and Xg are OpenDSS's defaults unless given
(0.01805 and 0.155081 ohm per kft: Carson's at 60 Hz and rho = 100 ohm m; not zero).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mgflow.phase.transforms import CMatrix, kron_reduce, symmetric_from_sequence, two_terminal_series

KM_PER_KFT = 0.3048

# OpenDSS applies these raw numbers per unit of whatever length unit a line uses (it does not
# rescale them with `units=`): a reader of a .dss passes them divided by that unit's length in km.
OPENDSS_RG_OHM_PER_UNIT = 0.01805
OPENDSS_XG_OHM_PER_UNIT = 0.155081


@dataclass(frozen=True)
class EarthReturn:
    """The earth-return terms of a linecode or a line given by matrices or sequence data."""

    rg_ohm_per_km: float = OPENDSS_RG_OHM_PER_UNIT / KM_PER_KFT
    xg_ohm_per_km: float = OPENDSS_XG_OHM_PER_UNIT / KM_PER_KFT
    rho_ohm_m: float = 100.0

    def kxg_ohm_per_km(self, base_frequency_hz: float) -> float:
        """Xg per unit of ln(1/sqrt(f)) change: Xg / ln(658.5 sqrt(rho / f_base))."""
        return self.xg_ohm_per_km / math.log(658.5 * math.sqrt(self.rho_ohm_m / base_frequency_hz))


NO_EARTH_CORRECTION = EarthReturn(rg_ohm_per_km=0.0, xg_ohm_per_km=0.0)


@dataclass(frozen=True, eq=False)
class LineMatrices:
    """A line by its phase matrices (n x n, per km, at the base frequency) and its length.

    Conductor order of the Yprim: the n conductors at terminal 1, then the n at terminal 2.
    """

    r_ohm_per_km: NDArray[np.float64]
    x_ohm_per_km: NDArray[np.float64]
    c_nf_per_km: NDArray[np.float64]
    length_km: float
    base_frequency_hz: float = 60.0
    earth: EarthReturn = field(default_factory=EarthReturn)

    @property
    def n_conductors(self) -> int:
        return int(np.asarray(self.r_ohm_per_km).shape[0])


@dataclass(frozen=True)
class LineSequence:
    """A line by its sequence data; OpenDSS's defaults (given per kft there) converted to per km."""

    r1_ohm_per_km: float = 0.0580 / KM_PER_KFT
    x1_ohm_per_km: float = 0.1206 / KM_PER_KFT
    r0_ohm_per_km: float = 0.1784 / KM_PER_KFT
    x0_ohm_per_km: float = 0.4047 / KM_PER_KFT
    c1_nf_per_km: float = 3.4 / KM_PER_KFT
    c0_nf_per_km: float = 1.6 / KM_PER_KFT
    length_km: float = KM_PER_KFT
    n_phases: int = 3
    base_frequency_hz: float = 60.0
    earth: EarthReturn = field(default_factory=EarthReturn)


def matrix_from_lower_triangle(values: Sequence[float], n: int) -> NDArray[np.float64]:
    """An n x n symmetric matrix from its lower triangle row by row (OpenDSS's ``1 | 2 3 | ...``),
    or an n x n matrix from all n^2 values row by row."""
    vals = np.asarray(values, dtype=float)
    if vals.size == n * n:
        return np.array(vals.reshape(n, n))
    if vals.size != n * (n + 1) // 2:
        raise ValueError(f"a {n}-conductor matrix needs {n * (n + 1) // 2} or {n * n} values, got {vals.size}")
    out = np.zeros((n, n))
    out[np.tril_indices(n)] = vals
    return np.asarray(out + np.tril(out, -1).T)


def sequence_line_matrices(s: LineSequence) -> LineMatrices:
    """Phase matrices of a line given by sequence data (single-phase: Z1 and C1 alone)."""
    z1 = complex(s.r1_ohm_per_km, s.x1_ohm_per_km)
    z0 = complex(s.r0_ohm_per_km, s.x0_ohm_per_km)
    z = symmetric_from_sequence(z1, z0, s.n_phases)
    c = symmetric_from_sequence(complex(s.c1_nf_per_km), complex(s.c0_nf_per_km), s.n_phases).real
    return LineMatrices(z.real, z.imag, c, s.length_km, s.base_frequency_hz, s.earth)


def kron_line_matrices(p: LineMatrices, neutral: int | None = None) -> LineMatrices:
    """The matrices with one conductor (default the last; OpenDSS's linecode ``kron=yes``,
    ``neutral=``) folded in: Z Kron-reduced (the neutral's drop is zero, bonded at both ends), C's
    block of the other conductors (its voltage is zero). The earth-return law then applies to the
    reduced matrices, as OpenDSS applies it to a reduced linecode.
    """
    n = p.n_conductors
    eliminated = n - 1 if neutral is None else neutral
    if n < 2 or not 0 <= eliminated < n:
        raise ValueError(f"cannot eliminate conductor {eliminated} of a {n}-conductor line")
    keep = [k for k in range(n) if k != eliminated]
    z = kron_reduce(np.asarray(p.r_ohm_per_km) + 1j * np.asarray(p.x_ohm_per_km), keep)
    c = np.asarray(p.c_nf_per_km, dtype=float)[np.ix_(keep, keep)]
    return LineMatrices(z.real, z.imag, c, p.length_km, p.base_frequency_hz, p.earth)


def switch_line_matrices(n_phases: int = 3, base_frequency_hz: float = 60.0) -> LineMatrices:
    """A line with ``switch=yes``: OpenDSS sets r1 = x1 = r0 = x0 = 1 ohm, c1 = 1.1 nF, c0 = 1 nF
    per unit length and a length of 0.001 unit, with its default earth terms per that unit."""
    s = LineSequence(
        r1_ohm_per_km=1.0,
        x1_ohm_per_km=1.0,
        r0_ohm_per_km=1.0,
        x0_ohm_per_km=1.0,
        c1_nf_per_km=1.1,
        c0_nf_per_km=1.0,
        length_km=0.001,
        n_phases=n_phases,
        base_frequency_hz=base_frequency_hz,
        earth=EarthReturn(OPENDSS_RG_OHM_PER_UNIT, OPENDSS_XG_OHM_PER_UNIT),
    )
    return sequence_line_matrices(s)


def _series_z_per_km(p: LineMatrices, f_hz: float) -> CMatrix:
    """Series impedance per km at f (the length scales it last)."""
    m = f_hz / p.base_frequency_hz
    r = np.asarray(p.r_ohm_per_km, dtype=float)
    x = np.asarray(p.x_ohm_per_km, dtype=float)
    kxg = p.earth.kxg_ohm_per_km(p.base_frequency_hz) if p.earth.xg_ohm_per_km != 0.0 else 0.0
    xg_mod = 0.5 * kxg * math.log(m)
    z: CMatrix = (r + p.earth.rg_ohm_per_km * (m - 1.0)) + 1j * (x - xg_mod) * m
    return z


def _shunt_half(p: LineMatrices, f_hz: float, length_km: float | NDArray[np.float64]) -> CMatrix:
    """Half the line's shunt admittance (at each end) at f; linear in f."""
    c = np.asarray(p.c_nf_per_km, dtype=float)
    b_per_hz = 2.0 * math.pi * c * 1e-9 * length_km  # the susceptance j 2 pi f C, C given at f_base
    return np.asarray(1j * b_per_hz * f_hz / 2.0, dtype=complex)


def line_yprim(p: LineMatrices, f_hz: float) -> CMatrix:
    """Yprim (2n x 2n, S) of a line at f: series Z(f)^-1 between the ends, half the shunt at each."""
    z = _series_z_per_km(p, f_hz) * p.length_km
    return two_terminal_series(np.linalg.inv(z), _shunt_half(p, f_hz, p.length_km))


def line_yprims(p: LineMatrices, lengths_km: NDArray[np.float64], f_hz: float) -> CMatrix:
    """The Yprims (k x 2n x 2n, S) at f of k lines that share ``p``'s matrices per km (a linecode's;
    ``p.length_km`` is not used) at the given lengths: each one equal to ``line_yprim`` of ``p`` at its
    length to the bit, the per-km terms formed once and the k inverses taken in one call."""
    length = np.asarray(lengths_km, dtype=float)[:, None, None]
    z = _series_z_per_km(p, f_hz)[None, :, :] * length
    return two_terminal_series(np.linalg.inv(z), _shunt_half(p, f_hz, length))


def line_yprim_dfreq(p: LineMatrices, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``line_yprim``: d(Z^-1) = -Z^-1 dZ Z^-1; the shunt is linear in f."""
    result: CMatrix = line_yprims_dfreq(p, np.array([p.length_km]), f_hz)[0]
    return result


def line_yprims_dfreq(p: LineMatrices, lengths_km: NDArray[np.float64], f_hz: float) -> CMatrix:
    """``line_yprim_dfreq`` of k lines sharing ``p``'s matrices per km at the given lengths (as
    ``line_yprims``), the k inverses taken in one call."""
    length = np.asarray(lengths_km, dtype=float)[:, None, None]
    m = f_hz / p.base_frequency_hz
    x = np.asarray(p.x_ohm_per_km, dtype=float)
    kxg = p.earth.kxg_ohm_per_km(p.base_frequency_hz) if p.earth.xg_ohm_per_km != 0.0 else 0.0
    xg_mod = 0.5 * kxg * math.log(m)
    dz = (p.earth.rg_ohm_per_km + 1j * (x - xg_mod - 0.5 * kxg)) * (length / p.base_frequency_hz)
    y = np.linalg.inv(_series_z_per_km(p, f_hz)[None, :, :] * length)
    return two_terminal_series(-y @ dz @ y, _shunt_half(p, f_hz, length) / f_hz)
