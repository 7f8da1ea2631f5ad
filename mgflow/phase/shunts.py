"""Capacitors and reactors, wye or delta (OpenDSS's Capacitor.pas and Reactor.pas).

A wye bank is a two-terminal element: unit i between conductor i of terminal 1 and conductor i
of terminal 2 (the ground, bus1.0.0.0, for a shunt bank, or another bus for a series one); Yprim
order terminal 1's n conductors then terminal 2's n. A delta bank has one terminal: unit i between
its conductors i and i+1 (n conductors, the ring closed, for three phases or more; n + 1 for one
or two phases).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgflow.phase.transforms import CMatrix, delta_stamp, opendss_matrix_from_sequence, two_terminal_series


class ShuntConnection(enum.Enum):
    WYE = "wye"
    DELTA = "delta"


def _phase_kv(kv: float, n_phases: int, conn: ShuntConnection) -> float:
    """The voltage across one unit: line-line for delta, kV/sqrt 3 for a 2- or 3-phase wye."""
    if conn is ShuntConnection.WYE and n_phases in (2, 3):
        return kv / math.sqrt(3.0)
    return kv


def _stamp(y_unit: complex, n_phases: int, conn: ShuntConnection) -> CMatrix:
    """Yprim of n equal units of admittance y_unit, wye (i to i') or delta (i to i+1)."""
    if conn is ShuntConnection.DELTA:
        return delta_stamp(y_unit, n_phases)
    out = np.zeros((2 * n_phases, 2 * n_phases), dtype=complex)
    for i in range(n_phases):
        j = i + n_phases
        out[i, i] += y_unit
        out[j, j] += y_unit
        out[i, j] -= y_unit
        out[j, i] -= y_unit
    return out


@dataclass(frozen=True)
class Capacitor:
    """A capacitor bank (one step) by its rating, or by its capacitance per unit when ``c_uf`` is set.

    ``r_ohm`` and ``xl_ohm`` (at the base frequency) are a series reactor of a wye filter bank.
    Defaults are OpenDSS's: 1200 kvar at 12.47 kV, three phases, wye.
    """

    kvar: float = 1200.0
    kv: float = 12.47
    n_phases: int = 3
    conn: ShuntConnection = ShuntConnection.WYE
    c_uf: float | None = None
    r_ohm: float = 0.0
    xl_ohm: float = 0.0
    base_frequency_hz: float = 60.0

    def capacitance_f(self) -> float:
        """Capacitance of one unit (farads): kvar / n at the unit's rated voltage and base frequency."""
        if self.c_uf is not None:
            return self.c_uf * 1e-6
        omega = 2.0 * math.pi * self.base_frequency_hz
        v_kv = _phase_kv(self.kv, self.n_phases, self.conn)
        return 1.0 / (omega * v_kv**2 * 1000.0 / (self.kvar / self.n_phases))


def _capacitor_unit(c: Capacitor, f_hz: float) -> tuple[complex, complex]:
    """One unit's admittance at f and its f-derivative."""
    b_per_hz = 2.0 * math.pi * c.capacitance_f()
    y_c, dy_c = complex(0.0, b_per_hz * f_hz), complex(0.0, b_per_hz)
    if c.r_ohm + abs(c.xl_ohm) == 0.0:
        return y_c, dy_c
    if c.conn is ShuntConnection.DELTA:
        raise ValueError("a delta capacitor with a series reactor is not modelled")
    m = f_hz / c.base_frequency_hz
    z = complex(c.r_ohm, c.xl_ohm * m) + 1.0 / y_c
    dz = complex(0.0, c.xl_ohm / c.base_frequency_hz) - dy_c / y_c**2
    return 1.0 / z, -dz / z**2


def capacitor_yprim(c: Capacitor, f_hz: float) -> CMatrix:
    """Yprim (2n x 2n, S) of a capacitor bank at f."""
    return _stamp(_capacitor_unit(c, f_hz)[0], c.n_phases, c.conn)


def capacitor_yprim_dfreq(c: Capacitor, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``capacitor_yprim``."""
    return _stamp(_capacitor_unit(c, f_hz)[1], c.n_phases, c.conn)


@dataclass(frozen=True)
class Reactor:
    """A reactor by its rating (kvar at kv; X from it) or, when ``x_ohm`` is set, by R + jX per unit.

    ``rp_ohm`` is a resistance in parallel with each unit. Defaults are OpenDSS's: 100 kvar at
    12.47 kV, three phases, wye, R = 0.
    """

    kvar: float = 100.0
    kv: float = 12.47
    n_phases: int = 3
    conn: ShuntConnection = ShuntConnection.WYE
    r_ohm: float = 0.0
    x_ohm: float | None = None
    rp_ohm: float | None = None
    base_frequency_hz: float = 60.0

    def reactance_ohm(self) -> float:
        """Reactance of one unit at the base frequency."""
        if self.x_ohm is not None:
            return self.x_ohm
        v_kv = _phase_kv(self.kv, self.n_phases, self.conn)
        return v_kv**2 * 1000.0 / (self.kvar / self.n_phases)


def _reactor_unit(r: Reactor, f_hz: float) -> tuple[complex, complex]:
    l_per_hz = r.reactance_ohm() / r.base_frequency_hz  # 2 pi L
    z = complex(r.r_ohm, l_per_hz * f_hz)
    y = 1.0 / z
    dy = -complex(0.0, l_per_hz) / z**2
    if r.rp_ohm is not None and r.rp_ohm != 0.0:
        y += 1.0 / r.rp_ohm
    return y, dy


def reactor_yprim(r: Reactor, f_hz: float) -> CMatrix:
    """Yprim (2n x 2n, S) of a reactor at f."""
    return _stamp(_reactor_unit(r, f_hz)[0], r.n_phases, r.conn)


def reactor_yprim_dfreq(r: Reactor, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``reactor_yprim``."""
    return _stamp(_reactor_unit(r, f_hz)[1], r.n_phases, r.conn)


@dataclass(frozen=True, eq=False)
class ReactorMatrix:
    """A reactor by its n x n R and X matrices (ohm, X at the base frequency), series or parallel.

    Series: Y = (R + j X m)^-1 between terminal i and i', m = f / f_base. Parallel (OpenDSS's
    ``parallel=yes``): Y = R^-1 + (j X m)^-1, the R and X branches side by side.
    """

    r_ohm: NDArray[np.float64]
    x_ohm: NDArray[np.float64]
    parallel: bool = False
    base_frequency_hz: float = 60.0

    @classmethod
    def from_sequence(
        cls,
        z1_ohm: complex,
        z0_ohm: complex,
        z2_ohm: complex | None = None,
        n_phases: int = 3,
        base_frequency_hz: float = 60.0,
    ) -> ReactorMatrix:
        """OpenDSS's reactor by Z1, Z0 (Z2 = Z1 unless given): its phase matrix, series."""
        if n_phases == 1:
            # Reactor.pas divides the single-phase Z1 by 3 as it does the sum Z0 + Z1 + Z2: kept,
            # since the published feeders are solved with it
            z = np.array([[z1_ohm / 3.0]], dtype=complex)
        else:
            z = opendss_matrix_from_sequence(z1_ohm, z1_ohm if z2_ohm is None else z2_ohm, z0_ohm, n_phases)
        return cls(z.real, z.imag, False, base_frequency_hz)


def _reactor_matrix_y(r: ReactorMatrix, f_hz: float) -> tuple[CMatrix, CMatrix]:
    m = f_hz / r.base_frequency_hz
    rm, xm = np.asarray(r.r_ohm, dtype=float), np.asarray(r.x_ohm, dtype=float)
    if r.parallel:
        b = np.linalg.inv(-xm)  # (j X)^-1 = j (-X)^-1
        return np.asarray(np.linalg.inv(rm) + 1j * b / m, dtype=complex), np.asarray(
            -1j * b / (m * m * r.base_frequency_hz), dtype=complex
        )
    y = np.linalg.inv(rm + 1j * xm * m)
    return np.asarray(y, dtype=complex), np.asarray(-y @ (1j * xm / r.base_frequency_hz) @ y, dtype=complex)


def reactor_matrix_yprim(r: ReactorMatrix, f_hz: float) -> CMatrix:
    """Yprim (2n x 2n, S) of a reactor given by matrices or sequence impedances, at f."""
    return two_terminal_series(_reactor_matrix_y(r, f_hz)[0])


def reactor_matrix_yprim_dfreq(r: ReactorMatrix, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``reactor_matrix_yprim``."""
    return two_terminal_series(_reactor_matrix_y(r, f_hz)[1])
