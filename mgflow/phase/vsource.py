"""The Vsource's Thevenin equivalent (OpenDSS's VSource.pas): EMFs behind a phase impedance.

The source impedance comes from one of three forms, as OpenDSS resolves them:
- short-circuit powers MVAsc3, MVAsc1 with X1/R1 and X0/R0 (the default: 2000 and 2100 MVA, 4, 3);
- short-circuit currents Isc3, Isc1 (A) with the same ratios;
- sequence impedances Z1, Z0 (Z2 = Z1 unless given), in ohms or in per unit of kV^2 / baseMVA.
Z1 follows from the three-phase short circuit, Z0 from the single-phase one, |V / (2 Z1 + Z0) / 3|
= Isc1, solved for R0 with X0 = R0 (X0/R0). The phase matrix has self (Z0 + Z1 + Z2) / 3 and, with
Z2 != Z1, the two mutuals of the symmetrical-component transform (with OpenDSS's a, truncated to six
digits). Its reactances scale with f.
Terminal 1 is the source's bus, terminal 2 its other end (ground by default): Yprim 2n x 2n.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mgflow.phase.transforms import CMatrix, opendss_matrix_from_sequence, two_terminal_series


@dataclass(frozen=True)
class Vsource:
    """OpenDSS's Vsource: voltage, angle and short-circuit data; OpenDSS's defaults.

    The impedance form in force is the Z form if ``z1_ohm`` or ``puz1`` is set, else the Isc form
    if ``isc3_a`` or ``isc1_a`` is set (the other taking OpenDSS's default), else the MVAsc form.
    """

    basekv: float = 115.0
    pu: float = 1.0
    angle_deg: float = 0.0
    n_phases: int = 3
    mvasc3: float = 2000.0
    mvasc1: float = 2100.0
    x1r1: float = 4.0
    x0r0: float = 3.0
    isc3_a: float | None = None
    isc1_a: float | None = None
    z1_ohm: complex | None = None
    z0_ohm: complex | None = None
    z2_ohm: complex | None = None
    puz1: complex | None = None
    puz0: complex | None = None
    puz2: complex | None = None
    base_mva: float = 100.0
    base_frequency_hz: float = 60.0


def _largest_root(a: float, b: float, c: float) -> float:
    """The larger root of a x^2 + b x + c (OpenDSS's QuadSolver)."""
    if a == 0.0:
        return -c / b if b != 0.0 else 0.0
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        raise ValueError("the short-circuit data give no real-valued R0")
    mid = math.sqrt(disc)
    return max((-b + mid) / (2.0 * a), (-b - mid) / (2.0 * a))


def _from_short_circuit(v: Vsource, mvasc3: float, isc1_a: float) -> tuple[complex, complex]:
    factor = 1.0 if v.n_phases == 1 else math.sqrt(3.0)
    x1 = v.basekv**2 / mvasc3 / math.sqrt(1.0 + 1.0 / v.x1r1**2)
    r1 = x1 / v.x1r1
    r0 = _largest_root(
        1.0 + v.x0r0**2,
        4.0 * (r1 + x1 * v.x0r0),
        4.0 * (r1 * r1 + x1 * x1) - (3.0 * v.basekv * 1000.0 / factor / isc1_a) ** 2,
    )
    return complex(r1, x1), complex(r0, r0 * v.x0r0)


def sequence_impedances_ohm(v: Vsource) -> tuple[complex, complex, complex]:
    """(Z1, Z2, Z0) in ohms at the base frequency, from the form in force."""
    factor = 1.0 if v.n_phases == 1 else math.sqrt(3.0)
    if v.z1_ohm is not None or v.puz1 is not None:
        if v.puz1 is not None:
            zbase = v.basekv**2 / v.base_mva
            z1 = v.puz1 * zbase
            z2 = (v.puz2 if v.puz2 is not None else v.puz1) * zbase
            z0 = (v.puz0 if v.puz0 is not None else v.puz1) * zbase
        else:
            assert v.z1_ohm is not None
            z1 = v.z1_ohm
            z2 = v.z2_ohm if v.z2_ohm is not None else z1
            z0 = v.z0_ohm if v.z0_ohm is not None else z1
        if v.n_phases == 1:
            z0 = z2 = z1
        return complex(z1), complex(z2), complex(z0)
    if v.isc3_a is not None or v.isc1_a is not None:
        isc3 = v.isc3_a if v.isc3_a is not None else 10000.0
        isc1 = v.isc1_a if v.isc1_a is not None else 10540.0
        z1, z0 = _from_short_circuit(v, math.sqrt(3.0) * v.basekv * isc3 / 1000.0, isc1)
    else:
        z1, z0 = _from_short_circuit(v, v.mvasc3, v.mvasc1 * 1000.0 / (factor * v.basekv))
    return z1, z1, z0


def vsource_impedance_matrix(v: Vsource) -> CMatrix:
    """The n x n phase impedance (ohm) at the base frequency."""
    z1, z2, z0 = sequence_impedances_ohm(v)
    n = v.n_phases
    if z1 == z2:
        z_self = complex((2.0 * z1.real + z0.real) / 3.0, (2.0 * z1.imag + z0.imag) / 3.0)
        z_mutual = complex((z0.real - z1.real) / 3.0, (z0.imag - z1.imag) / 3.0)
        return np.asarray(np.full((n, n), z_mutual) + np.eye(n) * (z_self - z_mutual), dtype=complex)
    return opendss_matrix_from_sequence(z1, z2, z0, n)


def _impedance_at(v: Vsource, f_hz: float) -> tuple[CMatrix, CMatrix]:
    z = vsource_impedance_matrix(v)
    m = f_hz / v.base_frequency_hz
    dz = 1j * z.imag / v.base_frequency_hz
    return np.asarray(z.real + 1j * z.imag * m, dtype=complex), np.asarray(dz, dtype=complex)


def vsource_yprim(v: Vsource, f_hz: float) -> CMatrix:
    """Yprim (2n x 2n, S) of the source's impedance at f (its reactances scaled by f / f_base)."""
    z, _ = _impedance_at(v, f_hz)
    return two_terminal_series(np.linalg.inv(z))


def vsource_yprim_dfreq(v: Vsource, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``vsource_yprim``."""
    z, dz = _impedance_at(v, f_hz)
    y = np.linalg.inv(z)
    return two_terminal_series(-y @ dz @ y)


def vsource_emf(v: Vsource) -> CMatrix:
    """The open-circuit phase voltages (V) at the base frequency: positive sequence from ``angle_deg``.

    Their magnitude is kV pu / (2 sin(pi / n)) (kV / sqrt 3 for three phases; kV pu for one).
    """
    n = v.n_phases
    vmag = v.basekv * v.pu * 1000.0 if n == 1 else v.basekv * v.pu * 1000.0 / 2.0 / math.sin(math.pi / n)
    angles = np.deg2rad(v.angle_deg - 360.0 * np.arange(n) / n)
    return np.asarray(vmag * np.exp(1j * angles), dtype=complex)
