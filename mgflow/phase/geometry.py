"""Line constants from conductor geometry and wire data (OpenDSS's LineConstants.pas).

Series impedance per metre of conductors i, j above a homogeneous earth of resistivity rho:

    Z_ii = Zint_i + j w mu0 / 2 pi ln(1 / GMR_i) + Ze_ii,     Z_ij = j w mu0 / 2 pi ln(1 / D_ij) + Ze_ij,

with the earth term Ze by one of three models (OpenDSS's ``Set EarthModel``):
- Carson (simple): Ze = w mu0 / 8 + j w mu0 / 2 pi ln(658.5 sqrt(rho / f)), the same for every pair;
- full Carson: Carson's series in m = 2.8099e-3 D'_ij sqrt(f / rho) (D' the distance to the image)
  to its fourth-order terms, in the notation of Tleis (Power System Modelling and Fault Analysis);
- Deri (OpenDSS's default): the complex-depth image, Ze_ij = j w mu0 / 2 pi ln(D''_ij) with the
  images at h + 2p, p = 1 / sqrt(j w mu0 / rho); its internal impedance has skin effect (Bessel
  functions of a round conductor).
Between 40 Hz and 1 kHz OpenDSS uses the published GMR and drops the internal reactance (the
GMR already holds it); outside that band it uses the radius and keeps it. Shunt: the potential
coefficients ln(2 h / r) and ln(D'_ij / D_ij) over 2 pi e0, inverted. Neutrals not kept are Kron-
reduced out of Z (their voltage is zero at both ends) and dropped from C (the block of the
inverted potential matrix). OpenDSS's constants are used (mu0 = 12.56637e-7, e0 = 8.854e-12):
with the exact ones the figures differ from OpenDSS's by ~5e-8 relative.
"""

from __future__ import annotations

import cmath
import enum
import math
from dataclasses import dataclass

import numpy as np

from mgflow.phase.transforms import CMatrix, kron_reduce, kron_reduce_dfreq, two_terminal_series

MU0_H_PER_M = 12.56637e-7
E0_F_PER_M = 8.854e-12
_TWOPI = 6.283185307  # LineConstants.pas's own constant, kept for a bit-level match

# Carson's series coefficients (LineConstants.pas)
_B1 = 1.0 / (3.0 * math.sqrt(2.0))
_B2 = 1.0 / 16.0
_B3 = _B1 / 3.0 / 5.0
_B4 = _B2 / 4.0 / 6.0
_D2 = _B2 * math.pi / 4.0
_D4 = _B4 * math.pi / 4.0
_C2 = 1.3659315
_C4 = _C2 + 1.0 / 4.0 + 1.0 / 6.0


class EarthModel(enum.Enum):
    CARSON = "carson"
    FULL_CARSON = "fullcarson"
    DERI = "deri"


@dataclass(frozen=True)
class WireData:
    """One conductor: GMR and radius (m), resistance at DC and at power frequency (ohm/km).

    ``capradius_m`` is the radius for the capacitance (bundles); None takes ``radius_m``.
    """

    gmr_m: float
    radius_m: float
    rdc_ohm_per_km: float
    rac_ohm_per_km: float
    capradius_m: float | None = None

    @classmethod
    def completed(
        cls,
        *,
        gmr_m: float | None = None,
        radius_m: float | None = None,
        rdc_ohm_per_km: float | None = None,
        rac_ohm_per_km: float | None = None,
        capradius_m: float | None = None,
    ) -> WireData:
        """Fill what is missing as OpenDSS does: Rac = 1.02 Rdc, GMR = 0.7788 radius (solid round)."""
        if gmr_m is None and radius_m is None:
            raise ValueError("a wire needs its GMR or its radius")
        if rdc_ohm_per_km is None and rac_ohm_per_km is None:
            raise ValueError("a wire needs its DC or its AC resistance")
        gmr = gmr_m if gmr_m is not None else 0.7788 * float(radius_m)  # type: ignore[arg-type]
        radius = radius_m if radius_m is not None else gmr / 0.7788
        rac = rac_ohm_per_km if rac_ohm_per_km is not None else 1.02 * float(rdc_ohm_per_km)  # type: ignore[arg-type]
        rdc = rdc_ohm_per_km if rdc_ohm_per_km is not None else rac / 1.02
        return cls(gmr, radius, rdc, rac, capradius_m)


@dataclass(frozen=True)
class ConcentricNeutral:
    """A concentric-neutral cable beyond its core's WireData (OpenDSS's CNData): k strands of the given
    diameter, GMR and resistance on a circle of diameter ``dia_cable_m - dia_strand_m``, and the
    insulation (outer diameter ``dia_ins_m``, thickness ``ins_layer_m``, relative permittivity)."""

    k_strands: int
    dia_strand_m: float
    gmr_strand_m: float
    r_strand_ohm_per_km: float
    dia_cable_m: float
    dia_ins_m: float
    ins_layer_m: float
    eps_r: float = 2.3


@dataclass(frozen=True)
class LineGeometry:
    """Conductors at (x_m, h_m) above earth; the first ``n_phases`` are the phases.

    ``kron_neutrals`` (OpenDSS's ``reduce=yes``; a line by LineSpacing + wires always reduces)
    folds the remaining conductors into the phases; otherwise every conductor stays a terminal
    conductor of the line. With ``cables`` the phases are
    concentric-neutral cables (buried: heights may be negative, only their depth |h| counts): their
    neutrals are always reduced, and the shunt is each cable's own insulation (bare neutrals: none).
    Yprim order: terminal 1's conductors (phases, then the neutrals kept) then terminal 2's.
    """

    wires: tuple[WireData, ...]
    x_m: tuple[float, ...]
    h_m: tuple[float, ...]
    n_phases: int
    length_km: float
    rho_ohm_m: float = 100.0
    earth_model: EarthModel = EarthModel.DERI
    kron_neutrals: bool = False
    cables: tuple[ConcentricNeutral, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.wires)
        if not (len(self.x_m) == len(self.h_m) == n) or not 1 <= self.n_phases <= n:
            raise ValueError("a geometry needs one x, h and wire per conductor and 1..n phases")
        if self.cables and len(self.cables) != self.n_phases:
            raise ValueError("a cable geometry needs one concentric neutral per phase")
        if not self.cables and any(h <= 0.0 for h in self.h_m):
            raise ValueError("overhead conductor heights must be > 0")

    @property
    def n_conductors(self) -> int:
        """Conductors per terminal: the phases, and the neutrals unless reduced."""
        return self.n_phases if self.kron_neutrals else len(self.wires)


def _bessel_i0_i1(z: complex) -> tuple[complex, complex]:
    """I0(z), I1(z) by their power series (|z| <= 35 here, where the series converges quickly)."""
    q = z * z / 4.0
    t0 = t1 = 1.0 + 0j  # term k of I0 is q^k/(k!)^2; of I1/(z/2) is q^k/(k!(k+1)!)
    i0 = i1 = 0j
    k = 0
    while True:
        i0 += t0
        i1 += t1
        if abs(t0) < 1e-17 * abs(i0) and abs(t1) < 1e-17 * abs(i1):
            break
        k += 1
        t0 *= q / (k * k)
        t1 *= q / (k * (k + 1))
    return i0, i1 * z / 2.0


def _z_internal(w: WireData, f_hz: float, model: EarthModel) -> tuple[complex, complex]:
    """Internal impedance per metre and its f-derivative."""
    omega = _TWOPI * f_hz
    if model is not EarthModel.DERI:
        return complex(w.rac_ohm_per_km / 1000.0, omega * MU0_H_PER_M / (8.0 * math.pi)), complex(
            0.0, _TWOPI * MU0_H_PER_M / (8.0 * math.pi)
        )
    rdc = w.rdc_ohm_per_km / 1000.0
    alpha = complex(1.0, 1.0) * math.sqrt(f_hz * MU0_H_PER_M / rdc)
    scale = math.sqrt(rdc * f_hz * MU0_H_PER_M) / 2.0
    if abs(alpha) > 35.0:
        g, dg_dalpha = 1.0 + 0j, 0j
    else:
        i0, i1 = _bessel_i0_i1(alpha)
        g = i0 / i1
        dg_dalpha = 1.0 - g * g + g / alpha  # (I0/I1)' with I0' = I1, I1' = I0 - I1/z
    z = complex(1.0, 1.0) * g * scale
    dz = z / (2.0 * f_hz) + complex(1.0, 1.0) * scale * dg_dalpha * alpha / (2.0 * f_hz)
    return z, dz


def _carson_series(m: float, theta: float) -> tuple[complex, complex]:
    """Carson's earth terms (P + jQ, without the w mu0 / pi factor) and their m-derivative."""
    c1, c2, c3, c4 = (math.cos(k * theta) for k in (1, 2, 3, 4))
    s2, s4 = math.sin(2.0 * theta), math.sin(4.0 * theta)
    l2 = math.log(math.exp(_C2) / m)
    l4 = math.log(math.exp(_C4) / m)
    p = math.pi / 8.0 - _B1 * m * c1 + _B2 * m * m * (l2 * c2 + theta * s2) + _B3 * m**3 * c3 - _D4 * m**4 * c4
    q = (
        0.5 * math.log(1.85138 / m)
        + _B1 * m * c1
        - _D2 * m * m * c2
        + _B3 * m**3 * c3
        - _B4 * m**4 * (l4 * c4 + theta * s4)
    )
    dp = -_B1 * c1 + _B2 * (2.0 * m * (l2 * c2 + theta * s2) - m * c2) + 3.0 * _B3 * m * m * c3 - 4.0 * _D4 * m**3 * c4
    dq = (
        -0.5 / m
        + _B1 * c1
        - 2.0 * _D2 * m * c2
        + 3.0 * _B3 * m * m * c3
        - _B4 * (4.0 * m**3 * (l4 * c4 + theta * s4) - m**3 * c4)
    )
    return complex(p, q), complex(dp, dq)


def _z_earth(g: LineGeometry, i: int, j: int, f_hz: float) -> tuple[complex, complex]:
    """Earth-return term Ze_ij per metre and its f-derivative."""
    omega = _TWOPI * f_hz
    k_f = _TWOPI * MU0_H_PER_M  # w mu0 = k_f f
    hi, hj = abs(g.h_m[i]), abs(g.h_m[j])
    dx = g.x_m[i] - g.x_m[j]
    if g.earth_model is EarthModel.CARSON:
        log_term = math.log(658.5 * math.sqrt(g.rho_ohm_m / f_hz))
        z = complex(omega * MU0_H_PER_M / 8.0, omega * MU0_H_PER_M / _TWOPI * log_term)
        return z, complex(k_f / 8.0, k_f / _TWOPI * (log_term - 0.5))
    if g.earth_model is EarthModel.FULL_CARSON:
        if i == j:
            d_image, theta = 2.0 * hi, 0.0
        else:
            d_image = math.sqrt((hi + hj) ** 2 + dx * dx)
            theta = math.acos((hi + hj) / d_image)
        m = 2.8099e-3 * d_image * math.sqrt(f_hz / g.rho_ohm_m)
        series, dseries = _carson_series(m, theta)
        series += 0.5j * math.log(d_image)  # OpenDSS adds the image distance's log back (its Z_ij holds ln 1/D)
        scale = omega * MU0_H_PER_M / math.pi
        return scale * series, (k_f / math.pi) * series + scale * dseries * m / (2.0 * f_hz)
    me = cmath.sqrt(complex(0.0, omega * MU0_H_PER_M / g.rho_ohm_m))
    p = 1.0 / me
    dp = -p / (2.0 * f_hz)
    factor = complex(0.0, omega * MU0_H_PER_M / _TWOPI)
    dfactor = complex(0.0, k_f / _TWOPI)
    if i == j:
        arg = 2.0 * (hi + p)
        dlog = dp / (hi + p)
    else:
        h = hi + hj + 2.0 * p
        arg = cmath.sqrt(h * h + dx * dx)
        dlog = h * 2.0 * dp / (h * h + dx * dx)
    log_arg = cmath.log(arg)
    return factor * log_arg, dfactor * log_arg + factor * dlog


def _self_term(g: LineGeometry, i: int, f_hz: float) -> tuple[complex, complex]:
    """Z_ii per metre (internal + spacing to the GMR or radius + earth) and its f-derivative."""
    w = g.wires[i]
    lfactor = complex(0.0, _TWOPI * f_hz * MU0_H_PER_M / _TWOPI)
    zi, dzi = _z_internal(w, f_hz, g.earth_model)
    if 40.0 < f_hz < 1000.0:
        zi, dzi = complex(zi.real, 0.0), complex(dzi.real, 0.0)
        spacing = lfactor * math.log(1.0 / w.gmr_m)
    else:
        spacing = lfactor * math.log(1.0 / w.radius_m)
    ze, dze = _z_earth(g, i, i, f_hz)
    return zi + spacing + ze, dzi + spacing / f_hz + dze


def _mutual_term(g: LineGeometry, i: int, j: int, d_m: float, f_hz: float) -> tuple[complex, complex]:
    """j w mu0 / 2 pi ln(1 / d) + Ze_ij per metre, with the earth term of positions i, j, and its derivative."""
    term = complex(0.0, _TWOPI * f_hz * MU0_H_PER_M / _TWOPI) * math.log(1.0 / d_m)
    ze, dze = _z_earth(g, i, j, f_hz)
    return term + ze, term / f_hz + dze


def _distance(g: LineGeometry, i: int, j: int) -> float:
    return math.hypot(g.x_m[i] - g.x_m[j], g.h_m[i] - g.h_m[j])


def _overhead_yc(g: LineGeometry, f_hz: float) -> CMatrix:
    n = len(g.wires)
    potential = np.zeros((n, n))
    for i, w in enumerate(g.wires):
        r_cap = w.capradius_m if w.capradius_m is not None else w.radius_m
        potential[i, i] = math.log(2.0 * g.h_m[i] / r_cap)
        for j in range(i):
            d_image = math.hypot(g.x_m[i] - g.x_m[j], g.h_m[i] + g.h_m[j])
            potential[i, j] = potential[j, i] = math.log(d_image / _distance(g, i, j))
    omega = _TWOPI * f_hz
    return np.asarray(np.linalg.inv(complex(0.0, -1.0 / (_TWOPI * E0_F_PER_M * omega)) * potential), dtype=complex)


def _cable_neutral_terms(g: LineGeometry, f_hz: float, z: CMatrix, dz: CMatrix) -> None:
    """Fill the rows of the concentric neutrals (after the n wires) of the extended Z (CNLineConstants.pas)."""
    n = len(g.wires)
    lfactor_per_hz = complex(0.0, MU0_H_PER_M)  # j w mu0 / 2 pi per Hz
    for i, cn in enumerate(g.cables):
        k = float(cn.k_strands)
        rad_cn = 0.5 * (cn.dia_cable_m - cn.dia_strand_m)
        gmr_cn = (cn.gmr_strand_m * k * rad_cn ** (k - 1.0)) ** (1.0 / k)
        ze, dze = _z_earth(g, i, i, f_hz)
        spacing = lfactor_per_hz * f_hz * math.log(1.0 / gmr_cn)
        z[n + i, n + i] = cn.r_strand_ohm_per_km / 1000.0 / k + spacing + ze
        dz[n + i, n + i] = spacing / f_hz + dze
        for j in range(i):  # neutral to neutral
            z[n + i, n + j], dz[n + i, n + j] = _mutual_term(g, i, j, _distance(g, i, j), f_hz)
            z[n + j, n + i], dz[n + j, n + i] = z[n + i, n + j], dz[n + i, n + j]
        for j in range(n):  # neutral to its own core, to the other cores and to bare neutrals
            d = rad_cn if i == j else (_distance(g, i, j) ** k - rad_cn**k) ** (1.0 / k)
            z[n + i, j], dz[n + i, j] = _mutual_term(g, i, j, d, f_hz)
            z[j, n + i], dz[j, n + i] = z[n + i, j], dz[n + i, j]


def geometry_z_yc_per_m(g: LineGeometry, f_hz: float) -> tuple[CMatrix, CMatrix, CMatrix, CMatrix]:
    """Z and jwC per metre of the n wires at f (cables' neutrals folded in, bare neutrals kept), and
    their f-derivatives: (Z, dZ, Yc, dYc)."""
    n = len(g.wires)
    size = n + len(g.cables)
    z = np.zeros((size, size), dtype=complex)
    dz = np.zeros((size, size), dtype=complex)
    for i in range(n):
        z[i, i], dz[i, i] = _self_term(g, i, f_hz)
        for j in range(i):
            z[i, j], dz[i, j] = _mutual_term(g, i, j, _distance(g, i, j), f_hz)
            z[j, i], dz[j, i] = z[i, j], dz[i, j]
    if g.cables:
        _cable_neutral_terms(g, f_hz, z, dz)
        keep = range(n)
        z, dz = kron_reduce(z, keep), kron_reduce_dfreq(z, dz, keep)
        yc = np.zeros((n, n), dtype=complex)
        for i, cn in enumerate(g.cables):
            r_out = 0.5 * cn.dia_ins_m
            yc[i, i] = 1j * _TWOPI * E0_F_PER_M * cn.eps_r * _TWOPI * f_hz / math.log(r_out / (r_out - cn.ins_layer_m))
    else:
        yc = _overhead_yc(g, f_hz)
    return z, dz, yc, np.asarray(yc / f_hz, dtype=complex)


def _terminal_matrices(g: LineGeometry, f_hz: float) -> tuple[CMatrix, CMatrix, CMatrix, CMatrix]:
    z, dz, yc, dyc = geometry_z_yc_per_m(g, f_hz)
    if g.kron_neutrals and g.n_phases < len(g.wires):
        keep = range(g.n_phases)
        z, dz = kron_reduce(z, keep), kron_reduce_dfreq(z, dz, keep)
        yc, dyc = yc[: g.n_phases, : g.n_phases], dyc[: g.n_phases, : g.n_phases]
    length_m = g.length_km * 1000.0
    return z * length_m, dz * length_m, yc * length_m, dyc * length_m


def geometry_line_yprim(g: LineGeometry, f_hz: float) -> CMatrix:
    """Yprim (S) of a line by its geometry at f: its earth terms are recomputed at f."""
    z, _, yc, _ = _terminal_matrices(g, f_hz)
    return two_terminal_series(np.linalg.inv(z), yc / 2.0)


def geometry_line_yprim_dfreq(g: LineGeometry, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``geometry_line_yprim`` (piecewise: OpenDSS switches from the GMR to
    the radius at 40 Hz and 1 kHz, where Yprim jumps)."""
    z, dz, _, dyc = _terminal_matrices(g, f_hz)
    y = np.linalg.inv(z)
    return two_terminal_series(-y @ dz @ y, dyc / 2.0)
