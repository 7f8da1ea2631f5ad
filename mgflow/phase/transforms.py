"""Shared helpers: Kron reduction, the Fortescue transform, sequence <-> phase matrices."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

CMatrix = NDArray[np.complex128]

# a = exp(j 2 pi / 3): V1 is the sequence a, b, c lagging by 120 degrees each.
A_OP = np.exp(2j * np.pi / 3)
FORTESCUE = np.array([[1, 1, 1], [1, A_OP**2, A_OP], [1, A_OP, A_OP**2]], dtype=complex)  # V_abc = F V_012
FORTESCUE_INV = np.conj(FORTESCUE).T / 3.0


def inverse_fortescue(v012: NDArray[np.complex128]) -> CMatrix:
    """Phase quantities (a, b, c) from sequence ones (0, 1, 2); works on the first axis."""
    return np.asarray(np.tensordot(FORTESCUE, np.asarray(v012, dtype=complex), axes=1), dtype=complex)


def fortescue(v_abc: NDArray[np.complex128]) -> CMatrix:
    """Sequence quantities V0, V1, V2 of phase quantities Va, Vb, Vc (first axis of length 3)."""
    return np.asarray(np.tensordot(FORTESCUE_INV, np.asarray(v_abc, dtype=complex), axes=1), dtype=complex)


def vuf(v_abc: NDArray[np.complex128]) -> float:
    """Voltage unbalance factor |V2| / |V1| (IEC 61000-4-30); nan where V1 is nil (round-off of the rest)."""
    _, v1, v2 = fortescue(v_abc)
    scale = float(np.max(np.abs(v_abc)))
    return float(abs(v2) / abs(v1)) if abs(v1) > 1e-12 * scale else float("nan")


def sequence_impedances(z_abc: CMatrix) -> CMatrix:
    """F^-1 Z F of a 3x3 phase matrix: diagonal (Z0, Z1, Z2) when Z is symmetric circulant."""
    return np.asarray(FORTESCUE_INV @ np.asarray(z_abc, dtype=complex) @ FORTESCUE, dtype=complex)


def symmetric_from_sequence(z1: complex, z0: complex, n_phases: int) -> CMatrix:
    """The n x n phase matrix with self (2 Z1 + Z0) / 3 and mutual (Z0 - Z1) / 3.

    A single-phase element has no zero-sequence path of its own: OpenDSS takes Z1 for it.
    """
    if n_phases == 1:
        return np.array([[z1]], dtype=complex)
    z_self = (2.0 * z1 + z0) / 3.0
    z_mutual = (z0 - z1) / 3.0
    return np.asarray(np.full((n_phases, n_phases), z_mutual) + np.eye(n_phases) * (z_self - z_mutual), dtype=complex)


# OpenDSS's a (DSSGlobals.pas: CALPHA conjugated), truncated to six digits; kept where OpenDSS uses
# it so that its matrices are matched to round-off (the exact a moves the mutuals by ~7e-7 relative).
A_OPENDSS = complex(-0.5, 0.866025)


def opendss_matrix_from_sequence(z1: complex, z2: complex, z0: complex, n_phases: int) -> CMatrix:
    """The phase matrix OpenDSS builds from Z1, Z2, Z0 when Z2 may differ from Z1 (Vsource, Reactor).

    Self (Z0 + Z1 + Z2) / 3 (Z1 for one phase); for three phases the two mutuals
    (Z0 + a^2 Z1 + a Z2) / 3 below the diagonal (b-a, c-b, a-c) and (Z0 + a Z1 + a^2 Z2) / 3 above,
    with OpenDSS's truncated a; two phases get no mutuals (OpenDSS leaves them undefined: zero).
    """
    if n_phases == 1:
        return np.array([[z1]], dtype=complex)
    z = np.eye(n_phases, dtype=complex) * ((z2 + z1 + z0) / 3.0)
    if n_phases == 3:
        a, a2 = A_OPENDSS, A_OPENDSS * A_OPENDSS
        below = (a2 * z1 + a * z2 + z0) / 3.0
        above = (a2 * z2 + a * z1 + z0) / 3.0
        z[1, 0] = z[2, 1] = z[0, 2] = below
        z[0, 1] = z[1, 2] = z[2, 0] = above
    return z


def _split(n: int, keep: Sequence[int]) -> tuple[list[int], list[int]]:
    kept = list(keep)
    if len(set(kept)) != len(kept) or any(k < 0 or k >= n for k in kept):
        raise ValueError(f"keep must name distinct rows of a {n} x {n} matrix: {kept}")
    return kept, [k for k in range(n) if k not in set(kept)]


def kron_reduce(m: CMatrix, keep: Sequence[int]) -> CMatrix:
    """Schur complement M_kk - M_ke M_ee^-1 M_ek, eliminating the rows not in ``keep``.

    On a node admittance matrix this eliminates nodes with no injection; on a line's series
    impedance matrix it eliminates conductors with no voltage drop along the line (neutrals
    bonded to earth at both ends), which is how neutrals not kept explicit are folded in.
    """
    m = np.asarray(m, dtype=complex)
    k, e = _split(m.shape[0], keep)
    if not e:
        return np.array(m[np.ix_(k, k)])
    m_ee_inv_m_ek = np.linalg.solve(m[np.ix_(e, e)], m[np.ix_(e, k)])
    return np.asarray(m[np.ix_(k, k)] - m[np.ix_(k, e)] @ m_ee_inv_m_ek, dtype=complex)


def kron_reduce_dfreq(m: CMatrix, dm: CMatrix, keep: Sequence[int]) -> CMatrix:
    """Derivative of ``kron_reduce(m, keep)`` given dm, the derivative of m (same variable)."""
    m = np.asarray(m, dtype=complex)
    dm = np.asarray(dm, dtype=complex)
    k, e = _split(m.shape[0], keep)
    if not e:
        return np.array(dm[np.ix_(k, k)])
    m_ee = m[np.ix_(e, e)]
    left = np.linalg.solve(m_ee.T, m[np.ix_(k, e)].T).T  # M_ke M_ee^-1
    right = np.linalg.solve(m_ee, m[np.ix_(e, k)])  # M_ee^-1 M_ek
    return np.asarray(
        dm[np.ix_(k, k)] - dm[np.ix_(k, e)] @ right - left @ dm[np.ix_(e, k)] + left @ dm[np.ix_(e, e)] @ right,
        dtype=complex,
    )


def two_terminal_series(y_series: NDArray[Any], y_shunt_each_end: NDArray[Any] | None = None) -> CMatrix:
    """[[Y, -Y], [-Y, Y]] plus a shunt at each end: a series element between two terminals. On a
    stack of Y (..., n, n), with shunts of that shape or one for all, the stack of Yprims."""
    y = np.asarray(y_series, dtype=complex)
    n = y.shape[-1]
    # filled block by block (np.block costs ~20x the arithmetic on an element's 3 x 3 blocks)
    out = np.empty((*y.shape[:-2], 2 * n, 2 * n), dtype=complex)
    minus = -y
    out[..., :n, n:] = minus
    out[..., n:, :n] = minus
    own = y if y_shunt_each_end is None else y + y_shunt_each_end
    out[..., :n, :n] = own
    out[..., n:, n:] = own
    return out


def delta_stamp(y_unit: complex, n_phases: int) -> CMatrix:
    """n equal units of admittance y_unit from conductor i to i+1 of one terminal (OpenDSS's delta).

    Three or more phases close the ring (n conductors); one or two phases are a line-line unit and
    an open delta, with n + 1 conductors.
    """
    size = n_phases + 1 if n_phases in (1, 2) else n_phases
    out = np.zeros((size, size), dtype=complex)
    for i in range(n_phases):
        j = (i + 1) % size
        out[i, i] += y_unit
        out[j, j] += y_unit
        out[i, j] -= y_unit
        out[j, i] -= y_unit
    return out


def unit_voltage_v(kv: float, n_phases: int, wye: bool) -> float:
    """The voltage across one unit of a load, generator or winding (OpenDSS's VBase): kV / sqrt 3
    for a wye of 2 or 3 phases, else kV (line to line for delta, the unit's own for 1 phase)."""
    return kv * 1000.0 / math.sqrt(3.0) if wye and n_phases in (2, 3) else kv * 1000.0
