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
from collections.abc import Sequence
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

    ``r_ohm`` and ``xl_ohm`` (at the base frequency) are the series reactor of a filter bank (wye:
    in series with each unit; delta: on each phase conductor, as Capacitor.pas puts it).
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
    m = f_hz / c.base_frequency_hz
    z = complex(c.r_ohm, c.xl_ohm * m) + 1.0 / y_c
    dz = complex(0.0, c.xl_ohm / c.base_frequency_hz) - dy_c / y_c**2
    return 1.0 / z, -dz / z**2


def _has_series_reactor(c: Capacitor) -> bool:
    return c.r_ohm + abs(c.xl_ohm) > 0.0


def capacitor_yprim(c: Capacitor, f_hz: float) -> CMatrix:
    """Yprim (2n x 2n, S) of a capacitor bank at f."""
    if c.conn is ShuntConnection.DELTA and _has_series_reactor(c):
        return _delta_steps_y((c,), f_hz)[0]
    return _stamp(_capacitor_unit(c, f_hz)[0], c.n_phases, c.conn)


def capacitor_yprim_dfreq(c: Capacitor, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``capacitor_yprim``."""
    if c.conn is ShuntConnection.DELTA and _has_series_reactor(c):
        return _delta_steps_y((c,), f_hz)[1]
    return _stamp(_capacitor_unit(c, f_hz)[1], c.n_phases, c.conn)


# Capacitor.pas makes a delta stamp invertible by this factor on its phases' diagonal before it
# puts the series reactor in (so a delta filter's Yprim has a small real part OpenDSS keeps)
_DELTA_INVERTIBLE = 1.000001


def _delta_steps_y(steps: Sequence[Capacitor], f_hz: float) -> tuple[CMatrix, CMatrix]:
    """The delta steps that are on, as Capacitor.pas (DSS C-API 0.14) stamps them, and the
    f-derivative. Its work matrix W is not cleared between steps (a delta step is added into it,
    a wye step overwrites it), and Yprim is the sum of W after each step: of N plain steps on,
    step j counts N - j + 1 times. A step with a series reactor then replaces W by the filter:
    W's phases' diagonal times 1.000001, inverted, R + jXL m added to each phase conductor's
    diagonal, inverted back."""
    w = dw = total = dtotal = np.zeros((0, 0), dtype=complex)
    for k, c in enumerate(steps):
        n = c.n_phases
        b_per_hz = 2.0 * math.pi * c.capacitance_f()
        step, dstep = delta_stamp(complex(0.0, b_per_hz * f_hz), n), delta_stamp(complex(0.0, b_per_hz), n)
        w, dw = (step, dstep) if k == 0 else (w + step, dw + dstep)
        if _has_series_reactor(c):
            scale = np.ones(w.shape[0])
            scale[:n] = _DELTA_INVERTIBLE
            a, da = w * 1.0, dw * 1.0
            a[np.diag_indices_from(a)] *= scale
            da[np.diag_indices_from(da)] *= scale
            z = np.linalg.inv(a)
            z_l = np.zeros(a.shape[0], dtype=complex)
            z_l[:n] = complex(c.r_ohm, c.xl_ohm * f_hz / c.base_frequency_hz)
            dz_l = np.zeros(a.shape[0], dtype=complex)
            dz_l[:n] = complex(0.0, c.xl_ohm / c.base_frequency_hz)
            w = np.linalg.inv(z + np.diag(z_l))
            dw = -w @ (-z @ da @ z + np.diag(dz_l)) @ w
        total, dtotal = (w, dw) if k == 0 else (total + w, dtotal + dw)
    return np.asarray(total, dtype=complex), np.asarray(dtotal, dtype=complex)


@dataclass(frozen=True, eq=False)
class CapacitorMatrix:
    """A wye capacitor by its nodal capacitance matrix (n x n, microfarads; OpenDSS's ``cmatrix``):
    Y = j w C between terminal i and i'."""

    c_uf: NDArray[np.float64]
    base_frequency_hz: float = 60.0


def capacitor_matrix_yprim(c: CapacitorMatrix, f_hz: float) -> CMatrix:
    """Yprim (2n x 2n, S) of a capacitor by its C matrix at f."""
    return two_terminal_series(2j * math.pi * f_hz * 1e-6 * np.asarray(c.c_uf, dtype=float))


def capacitor_matrix_yprim_dfreq(c: CapacitorMatrix, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``capacitor_matrix_yprim`` (linear in f)."""
    return two_terminal_series(2j * math.pi * 1e-6 * np.asarray(c.c_uf, dtype=float))


@dataclass(frozen=True)
class CapacitorBank:
    """The steps of a multi-step capacitor that are on (OpenDSS's ``numsteps``, ``states``), each a
    ``Capacitor`` or a ``CapacitorMatrix`` on the same terminals: Yprim is their sum (a delta
    bank's, as OpenDSS accumulates it: ``_delta_steps_y``)."""

    steps: tuple[Capacitor | CapacitorMatrix, ...]


def _step_y(step: Capacitor | CapacitorMatrix, f_hz: float, dfreq: bool) -> CMatrix:
    if isinstance(step, CapacitorMatrix):
        return capacitor_matrix_yprim_dfreq(step, f_hz) if dfreq else capacitor_matrix_yprim(step, f_hz)
    return capacitor_yprim_dfreq(step, f_hz) if dfreq else capacitor_yprim(step, f_hz)


def _bank_y(b: CapacitorBank, f_hz: float, dfreq: bool) -> CMatrix:
    first = b.steps[0]
    if isinstance(first, Capacitor) and first.conn is ShuntConnection.DELTA:
        return _delta_steps_y([s for s in b.steps if isinstance(s, Capacitor)], f_hz)[1 if dfreq else 0]
    y = _step_y(first, f_hz, dfreq)
    for step in b.steps[1:]:  # added in OpenDSS's order, for its round-off
        y = y + _step_y(step, f_hz, dfreq)
    return y


def capacitor_bank_yprim(b: CapacitorBank, f_hz: float) -> CMatrix:
    """Yprim (S) of a multi-step capacitor at f: the sum of its steps'."""
    return _bank_y(b, f_hz, False)


def capacitor_bank_yprim_dfreq(b: CapacitorBank, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``capacitor_bank_yprim``."""
    return _bank_y(b, f_hz, True)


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
