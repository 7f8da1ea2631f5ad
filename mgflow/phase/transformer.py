"""Two- and three-winding transformers, single- and three-phase (OpenDSS's Transformer.pas).

The model of one phase, on a one-volt base: the short-circuit impedances between winding 1 and
each other winding (%R of both windings + j %X between them) and, for three windings, the mutual
terms (Z_1i + Z_1j - Z_ij) / 2 form ZB; Y_1volt = A^T ZB^-1 A with A = [-1 1 0; -1 0 1] eliminates
winding 1 as the reference. The no-load branch (%noloadloss, %imag) sits at winding 2, the one
closest to the core. Each winding's two ends get 1 / (V_base tap) on the turns ratio, giving the
2N x 2N terminal matrix of one phase, stamped once per phase between the conductors the winding
connects: wye, phase i to the winding's neutral conductor; delta, phase i to phase i +- 1.

Phase shift (OpenDSS's convention, ANSI): if windings 1 and 2 differ in connection, a delta winding
connects phase i to i-1 when the higher-voltage of the two is the delta, to i+1 when it is the wye;
so in both Dy and Yd the low-voltage side lags the high-voltage side by 30 degrees. Where windings 1
and 2 are alike, every delta connects i to i+1. ``hv_leads_lv`` (OpenDSS's leadlag=euro) reverses it.

Every terminal has n + 1 conductors (the phases, then the neutral; a delta winding's fourth is
unused): Yprim order terminal 1's n + 1, terminal 2's n + 1, ... A single-phase winding has two
conductors, its two ends. A wye winding whose neutral conductor the bus ties to ground (OpenDSS's
default bus.1.2.3 = bus.1.2.3.0) is a grounded wye; ``rneut_ohm`` puts an impedance from the neutral
to ground inside the element (0 with ``xneut_ohm`` 0: solidly, 1e6 S). OpenDSS's anti-float admittance
(ppm_antifloat, 1 ppm of each winding's base admittance, as an inductive susceptance) is kept: it is
part of the Yprim OpenDSS solves with.
"""

from __future__ import annotations

import enum
import functools
from dataclasses import dataclass

import numpy as np

from mgflow.phase.transforms import CMatrix, unit_voltage_v

SOLID_NEUTRAL_S = 1.0e6


class WindingConnection(enum.Enum):
    WYE = "wye"
    DELTA = "delta"


@dataclass(frozen=True)
class Winding:
    """One winding; OpenDSS's defaults (wye, 12.47 kV, 1000 kVA, 0.2 %R, tap 1, neutral open)."""

    conn: WindingConnection = WindingConnection.WYE
    kv: float = 12.47
    kva: float = 1000.0
    pct_r: float = 0.2
    tap_pu: float = 1.0
    rneut_ohm: float | None = None
    xneut_ohm: float = 0.0


@dataclass(frozen=True)
class Transformer:
    """A transformer of 2 or 3 windings; %X between windings on winding 1's kVA (OpenDSS's defaults:
    XHL 7 %, XHT 35 %, XLT 30 %); the base is winding 1's kVA."""

    windings: tuple[Winding, ...] = (Winding(), Winding())
    n_phases: int = 3
    xhl_pct: float = 7.0
    xht_pct: float = 35.0
    xlt_pct: float = 30.0
    pct_noloadloss: float = 0.0
    pct_imag: float = 0.0
    ppm_antifloat: float = 1.0
    hv_leads_lv: bool = False
    xrconst: bool = False
    base_frequency_hz: float = 60.0

    def __post_init__(self) -> None:
        if len(self.windings) not in (2, 3):
            raise ValueError("a transformer has 2 or 3 windings")

    @property
    def n_conductors(self) -> int:
        """Conductors per terminal."""
        return self.n_phases + 1


def _vbase_v(t: Transformer, w: Winding) -> float:
    """Voltage across one winding unit: line-neutral of a 2- or 3-phase wye, else kV."""
    return unit_voltage_v(w.kv, t.n_phases, w.conn is WindingConnection.WYE)


def _delta_direction(t: Transformer) -> int:
    w1, w2 = t.windings[0], t.windings[1]
    if w1.conn is w2.conn:
        return 1
    hv = w1 if w1.kv >= w2.kv else w2
    if hv.conn is WindingConnection.WYE:
        return -1 if t.hv_leads_lv else 1
    return 1 if t.hv_leads_lv else -1


def winding_ends(t: Transformer) -> list[list[int]]:
    """Per phase, the Yprim row of each winding end (2N of them: winding k's ends at 2k, 2k+1)."""
    n, nc = t.n_phases, t.n_conductors
    if n == 1:
        return [[k * nc + end for k in range(len(t.windings)) for end in (0, 1)]]
    direction = _delta_direction(t)
    refs = []
    for i in range(1, n + 1):  # OpenDSS's 1-based phase arithmetic, kept for its 2-phase cases
        row = []
        for k, w in enumerate(t.windings):
            row.append(k * nc + i - 1)
            if w.conn is WindingConnection.WYE:
                row.append(k * nc + n)
            else:
                other = i + direction
                if n > 2:
                    other = 1 if other > n else (n if other < 1 else other)
                elif other < 1:
                    other = 3
                row.append(k * nc + other - 1)
        refs.append(row)
    return refs


def _short_circuit_pu(t: Transformer) -> list[float]:
    """OpenDSS's XSC order: X between winding 1 and each other winding, then between the others."""
    return [t.xhl_pct / 100.0] if len(t.windings) == 2 else [t.xhl_pct / 100.0, t.xht_pct / 100.0, t.xlt_pct / 100.0]


def _one_phase_terminal(t: Transformer, f_hz: float) -> tuple[CMatrix, CMatrix]:
    """The 2N x 2N terminal admittance of one phase at f, and its f-derivative."""
    nw = len(t.windings)
    m = f_hz / t.base_frequency_hz
    r_mult = m if t.xrconst else 1.0
    va_base = t.windings[0].kva * 1000.0
    z_base = 1.0 / (va_base / t.n_phases)  # ohms on a one-volt base
    rpu = [w.pct_r / 100.0 for w in t.windings]
    xsc = _short_circuit_pu(t)
    zr = np.zeros((nw - 1, nw - 1))
    zx = np.zeros((nw - 1, nw - 1))
    for i in range(nw - 1):
        zr[i, i] = (rpu[0] + rpu[i + 1]) * z_base
        zx[i, i] = xsc[i] * z_base
    k = nw - 1
    for i in range(nw - 1):
        for j in range(i + 1, nw - 1):
            zr[i, j] = zr[j, i] = (zr[i, i] + zr[j, j] - (rpu[i + 1] + rpu[j + 1]) * z_base) * 0.5
            zx[i, j] = zx[j, i] = (zx[i, i] + zx[j, j] - xsc[k] * z_base) * 0.5
            k += 1
    zb = r_mult * zr + 1j * m * zx
    dzb = (zr if t.xrconst else 0.0 * zr) / t.base_frequency_hz + 1j * zx / t.base_frequency_hz
    yb = np.linalg.inv(zb)
    a = np.zeros((nw - 1, nw))
    a[:, 0] = -1.0
    a[np.arange(nw - 1), np.arange(1, nw)] = 1.0
    y1 = a.T @ yb @ a
    dy1 = a.T @ (-yb @ dzb @ yb) @ a
    g_core = t.pct_noloadloss / 100.0 / z_base
    b_mag = t.pct_imag / 100.0 / z_base
    y1[1, 1] += complex(g_core, -b_mag / m)
    dy1[1, 1] += complex(0.0, b_mag / (m * m * t.base_frequency_hz))
    turns = np.zeros((nw, 2 * nw))
    for w_idx, w in enumerate(t.windings):
        tap = w.tap_pu if w.tap_pu != 0.0 else 0.0001  # OpenDSS's guard against a zero tap
        turns[w_idx, 2 * w_idx] = 1.0 / (_vbase_v(t, w) * tap)
        turns[w_idx, 2 * w_idx + 1] = -1.0 / (_vbase_v(t, w) * tap)
    y_term = turns.T @ y1 @ turns
    dy_term = turns.T @ dy1 @ turns
    if t.ppm_antifloat != 0.0:
        for w_idx, w in enumerate(t.windings):
            y_ppm = _antifloat_s(t, w, va_base)
            y_term[2 * w_idx, 2 * w_idx] += y_ppm
            y_term[2 * w_idx + 1, 2 * w_idx + 1] += y_ppm
    return np.asarray(y_term, dtype=complex), np.asarray(dy_term, dtype=complex)


def _antifloat_s(t: Transformer, w: Winding, va_base: float) -> complex:
    """Half of ppm_antifloat of the winding's base admittance, as OpenDSS adds it (negative j)."""
    return complex(0.0, -t.ppm_antifloat * 1e-6 / (_vbase_v(t, w) ** 2 / (va_base / t.n_phases)) / 2.0)


def _assemble(t: Transformer, y_term: CMatrix) -> CMatrix:
    size = len(t.windings) * t.n_conductors
    out = np.zeros((size, size), dtype=complex)
    for refs in winding_ends(t):
        rows = np.asarray(refs)
        np.add.at(out, (rows[:, None], rows[None, :]), y_term)
    return out


def _neutral_adders(t: Transformer, f_hz: float) -> list[tuple[int, complex, complex]]:
    """(row, admittance, its f-derivative) added at each wye winding's neutral conductor."""
    m = f_hz / t.base_frequency_hz
    va_base = t.windings[0].kva * 1000.0
    out = []
    for k, w in enumerate(t.windings):
        if w.conn is not WindingConnection.WYE:
            continue
        row = k * t.n_conductors + t.n_conductors - 1
        if w.rneut_ohm is None:
            if t.ppm_antifloat != 0.0:
                out.append((row, _antifloat_s(t, w, va_base), 0j))
        elif w.rneut_ohm == 0.0 and w.xneut_ohm == 0.0:
            out.append((row, complex(SOLID_NEUTRAL_S), 0j))
        else:
            z = complex(w.rneut_ohm, w.xneut_ohm * m)
            out.append((row, 1.0 / z, -complex(0.0, w.xneut_ohm / t.base_frequency_hz) / z**2))
    return out


def transformer_yprim(t: Transformer, f_hz: float) -> CMatrix:
    """Yprim (N (n+1) square, S) of the transformer at f (reactances scale with f, %imag as 1/f)."""
    try:
        kept = _kept_yprim(t, f_hz)
    except TypeError:  # parameters that cannot be a key (windings in a list): formed afresh
        return _yprim(t, f_hz)
    return kept.copy()


def _yprim(t: Transformer, f_hz: float) -> CMatrix:
    y_term, _ = _one_phase_terminal(t, f_hz)
    out = _assemble(t, y_term)
    for row, y, _ in _neutral_adders(t, f_hz):
        out[row, row] += y
    return out


@functools.lru_cache(maxsize=1024)
def _kept_yprim(t: Transformer, f_hz: float) -> CMatrix:
    # by value: a feeder's transformers are a few designs (the 8500-node feeder: 1190 of 12), and
    # a control loop asks again for every one whose taps did not move
    out = _yprim(t, f_hz)
    out.setflags(write=False)
    return out


def transformer_yprim_dfreq(t: Transformer, f_hz: float) -> CMatrix:
    """d Yprim / d f (S/Hz) of ``transformer_yprim``."""
    _, dy_term = _one_phase_terminal(t, f_hz)
    out = _assemble(t, dy_term)
    for row, _, dy in _neutral_adders(t, f_hz):
        out[row, row] += dy
    return out
