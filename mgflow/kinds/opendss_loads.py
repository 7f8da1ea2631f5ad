"""OpenDSS's load models 1-8 as load kinds: the power each draws as a law of |V|.

Read from Load.pas of DSS C-API 0.14.5 (OpenDSS SVN 3723), the engine dss-python runs
(``DoConstantPQLoad`` ... ``DoZIPVModel``, ``SetNominalLoad``, ``InterpolateY95_YLow``,
``InterpolateY95I_YLow``). OpenDSS computes each phase's current I = Y(|V|) V or
I = conj(S(|V|) / V); the power it draws, S = V conj(I), is then a law of v = |V| / Vbase
alone, and every model's law is P = p F_P(v), Q = q F_Q(v), linear in the rated (p, q).

Each model is its law inside the band vminpu < v <= vmaxpu; outside it OpenDSS switches, the
same way for models 1, 3-8 (model 2 has no band):

- v <= vlowpu: the load's admittance at 1 p.u., S = (p + jq) v^2 (ZIPV included: the whole
  load, no coefficients, no drop-out);
- vlowpu < v <= vminpu: a ramp of the current's magnitude, linear in v from that admittance's
  current at vlowpu to the model's at vminpu (models 1, 3, 4 and ZIPV's P part ramp to the
  constant-power current 1 / vminpu, model 5 and ZIPV's I part to 1), or for models 6 and 7
  the admittance P / vminpu^2 with Q's fixed admittance (a jump at vlowpu);
- v > vmaxpu: an admittance, P / vmaxpu^2 (the constant-current parts P / vmaxpu), Q alike
  (models 6 and 7: Q's fixed admittance).

The switches are ``select`` (numpy's where, CasADi's if_else), so one law serves both array
modules. The frequency does not enter any law (dP/dnu = dQ/dnu = 0). ``v`` is measured on the
load's own base, as OpenDSS's VBase: kV line-to-neutral (kV / sqrt 3) for a wye load of 2 or
3 phases, kV itself for a wye load of 1 phase (or more than 3) and for any delta load, whose
|V| is line-to-line (open delta and 1-phase delta included).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from mgflow.case.keys import NONNEGATIVE, NUMBER, POSITIVE, Key
from mgflow.errors import CaseError
from mgflow.kinds.base import DRAWN_KEYS, LAG_KEY, LoadKind, power_keys_given

Piece = tuple[Any, Any]  # a factor of v and its derivative d/dv


def _casadi(*operands: Any) -> Any:
    """The CasADi module where an operand is a CasADi expression, else None (looked up in
    sys.modules: a numpy caller never imports CasADi)."""
    casadi = sys.modules.get("casadi")
    if casadi is not None and any(isinstance(x, (casadi.SX, casadi.MX, casadi.DM)) for x in operands):
        return casadi
    return None


def select(condition: Any, if_true: Any, if_false: Any) -> Any:
    """``if_true`` where ``condition`` holds, else ``if_false``: numpy's where, CasADi's
    if_else for CasADi operands."""
    casadi = _casadi(condition, if_true, if_false)
    if casadi is not None:
        return casadi.if_else(condition, if_true, if_false)
    return np.where(condition, if_true, if_false)


def _exp(x: Any) -> Any:
    casadi = _casadi(x)
    return casadi.exp(x) if casadi is not None else np.exp(x)


def _admittance(v: Any, scale: Any = 1.0) -> Piece:
    """scale v^2: a constant admittance (scale 1 is the load's admittance at 1 p.u.)."""
    return scale * v * v, 2.0 * scale * v


def _constant(v: Any) -> Piece:
    return 1.0 + 0.0 * v, 0.0 * v


def _current(v: Any) -> Piece:
    return v, 1.0 + 0.0 * v


def _exponential(v: Any, exponent: Any) -> Piece:
    return v**exponent, exponent * v ** (exponent - 1.0)


def _ramp(v: Any, vlow: Any, vmin: Any, i_at_vmin: Any) -> Piece:
    """v i(v), i linear from vlow at vlow (the admittance's current) to i_at_vmin at vmin."""
    # Where vlow >= vmin OpenDSS never reaches the ramp (v <= vlow comes first); a unit span
    # there keeps the unselected branch finite.
    span = select(vmin > vlow, vmin - vlow, 1.0)
    slope = (i_at_vmin - vlow) / span
    return v * (vlow + slope * (v - vlow)), vlow + slope * (2.0 * v - vlow)


def _sum(*terms: tuple[Any, Piece]) -> Piece:
    """sum of weight * piece."""
    return sum(w * f for w, (f, _) in terms), sum(w * d for w, (_, d) in terms)


def _product(a: Piece, b: Piece) -> Piece:
    return a[0] * b[0], a[0] * b[1] + a[1] * b[0]


@dataclass(frozen=True)
class Regions:
    """One axis (P or Q) of a model outside the admittance below vlowpu: its factor on the
    ramp (vlowpu, vminpu], in the band (vminpu, vmaxpu] and above vmaxpu."""

    ramp: Piece
    band: Piece
    high: Piece


def banded(v: Any, vlow: Any, vmin: Any, vmax: Any, axis: Regions) -> Piece:
    """OpenDSS's switch, in its order: v <= vlow, v <= vmin, v > vmax, else the band."""
    below = _admittance(v)
    value, slope = (
        select(v <= vlow, b, select(v <= vmin, r, select(v > vmax, h, n)))
        for b, r, n, h in zip(below, axis.ramp, axis.band, axis.high, strict=True)
    )
    return value, slope


# A model's two axes at v and its parameters: ((F_P, dF_P/dv), (F_Q, dF_Q/dv)).
Factors = Callable[..., tuple[Piece, Piece]]


def _constant_pq(v: Any, vmin: Any, vmax: Any, vlow: Any) -> tuple[Piece, Piece]:
    """Model 1: constant P and Q in the band."""
    axis = Regions(_ramp(v, vlow, vmin, 1.0 / vmin), _constant(v), _admittance(v, 1.0 / (vmax * vmax)))
    both = banded(v, vlow, vmin, vmax, axis)  # P's and Q's factors are one
    return both, both


def _constant_z(v: Any) -> tuple[Piece, Piece]:
    """Model 2: the admittance at 1 p.u. at every voltage."""
    return _admittance(v), _admittance(v)


def _motor(v: Any, vmin: Any, vmax: Any, vlow: Any) -> tuple[Piece, Piece]:
    """Model 3: constant P, Q of an admittance in the band (Q jumps at vminpu and vmaxpu)."""
    ramp, high = _ramp(v, vlow, vmin, 1.0 / vmin), _admittance(v, 1.0 / (vmax * vmax))
    return (
        banded(v, vlow, vmin, vmax, Regions(ramp, _constant(v), high)),
        banded(v, vlow, vmin, vmax, Regions(ramp, _admittance(v), high)),
    )


def _cvr(v: Any, vmin: Any, vmax: Any, vlow: Any, cvrwatts: Any, cvrvars: Any) -> tuple[Piece, Piece]:
    """Model 4: P = p v^cvrwatts, Q = q v^cvrvars in the band."""
    ramp, high = _ramp(v, vlow, vmin, 1.0 / vmin), _admittance(v, 1.0 / (vmax * vmax))
    return (
        banded(v, vlow, vmin, vmax, Regions(ramp, _exponential(v, cvrwatts), high)),
        banded(v, vlow, vmin, vmax, Regions(ramp, _exponential(v, cvrvars), high)),
    )


def _constant_i(v: Any, vmin: Any, vmax: Any, vlow: Any) -> tuple[Piece, Piece]:
    """Model 5: constant current magnitude in the band, S = (p + jq) v."""
    axis = Regions(_ramp(v, vlow, vmin, 1.0), _current(v), _admittance(v, 1.0 / vmax))
    both = banded(v, vlow, vmin, vmax, axis)  # P's and Q's factors are one
    return both, both


def _fixed_p(v: Any, vmin: Any, vmax: Any, vlow: Any) -> Piece:
    """Models 6 and 7's P: constant in the band, the admittances at vminpu and vmaxpu outside
    (no ramp: a jump at vlowpu)."""
    axis = Regions(_admittance(v, 1.0 / (vmin * vmin)), _constant(v), _admittance(v, 1.0 / (vmax * vmax)))
    return banded(v, vlow, vmin, vmax, axis)


def _fixed_q(v: Any, vmin: Any, vmax: Any, vlow: Any) -> tuple[Piece, Piece]:
    """Model 6: constant P, Q fixed at q in the band, q's admittance outside (Q jumps at
    vminpu and vmaxpu)."""
    z = _admittance(v)
    return _fixed_p(v, vmin, vmax, vlow), banded(v, vlow, vmin, vmax, Regions(z, _constant(v), z))


def _fixed_qz(v: Any, vmin: Any, vmax: Any, vlow: Any) -> tuple[Piece, Piece]:
    """Model 7: constant P, Q of a fixed admittance (q v^2 at every voltage)."""
    return _fixed_p(v, vmin, vmax, vlow), _admittance(v)


def _dropout(v: Any, cutoff: Any) -> Piece:
    """ZIPV's low-voltage drop-out, 0.5 (1 + tanh(500 (v - cutoff))) where cutoff > 0, written
    as OpenDSS computes it (exp, so that its tiny values match to the bit's scale); OpenDSS
    skips it where 500 (v - cutoff) >= 20, where it is 1 in doubles, and clamping there keeps
    exp finite."""
    x = 500.0 * (v - cutoff)
    e = _exp(2.0 * select(x < 20.0, x, 20.0))
    y = 0.5 * (1.0 + (e - 1.0) / (e + 1.0))
    on = cutoff > 0.0
    return select(on, y, 1.0), select(on, 1000.0 * y * (1.0 - y), 0.0)


def _zipv_axis(v: Any, vmin: Any, vmax: Any, vlow: Any, z: Any, i: Any, p: Any, cutoff: Any) -> Piece:
    """One axis of ZIPV: z v^2 + i v + p in the band, each part switched as its own model."""
    axis = Regions(
        _sum((z, _admittance(v)), (i, _ramp(v, vlow, vmin, 1.0)), (p, _ramp(v, vlow, vmin, 1.0 / vmin))),
        _sum((z, _admittance(v)), (i, _current(v)), (p, _constant(v))),
        _sum((z, _admittance(v)), (i, _admittance(v, 1.0 / vmax)), (p, _admittance(v, 1.0 / (vmax * vmax)))),
    )
    drop = _dropout(v, cutoff)
    scaled = Regions(_product(axis.ramp, drop), _product(axis.band, drop), _product(axis.high, drop))
    return banded(v, vlow, vmin, vmax, scaled)


def _zipv(
    v: Any,
    vmin: Any,
    vmax: Any,
    vlow: Any,
    z_p: Any,
    i_p: Any,
    p_p: Any,
    z_q: Any,
    i_q: Any,
    p_q: Any,
    cutoff: Any,
) -> tuple[Piece, Piece]:
    """Model 8: ZIPV, P = p (z_p v^2 + i_p v + p_p), Q likewise, times the drop-out."""
    return (
        _zipv_axis(v, vmin, vmax, vlow, z_p, i_p, p_p, cutoff),
        _zipv_axis(v, vmin, vmax, vlow, z_q, i_q, p_q, cutoff),
    )


def _law_of(factors: Factors) -> Callable[..., tuple[Any, Any]]:
    def law(v_pu: Any, nu: Any, p_pu: Any, q_pu: Any, *parameters: Any) -> tuple[Any, Any]:
        (fp, _), (fq, _) = factors(v_pu, *parameters)
        return p_pu * fp, q_pu * fq

    return law


def _derivative_of(factors: Factors) -> Callable[..., tuple[Any, Any, Any, Any]]:
    def derivative(v_pu: Any, nu: Any, p_pu: Any, q_pu: Any, *parameters: Any) -> tuple[Any, Any, Any, Any]:
        (_, dp), (_, dq) = factors(v_pu, *parameters)
        return p_pu * dp, q_pu * dq, 0.0 * p_pu, 0.0 * q_pu

    return derivative


def _law_and_slope_of(factors: Factors) -> Callable[..., tuple[Any, Any, Any, Any]]:
    def law_and_slope(v_pu: Any, nu: Any, p_pu: Any, q_pu: Any, *parameters: Any) -> tuple[Any, Any, Any, Any]:
        (fp, dp), (fq, dq) = factors(v_pu, *parameters)
        return p_pu * fp, q_pu * fq, p_pu * dp, q_pu * dq

    return law_and_slope


# OpenDSS's defaults (Load.pas, TLoadObj.Create).
VMINPU: Final = 0.95
VMAXPU: Final = 1.05
VLOWPU: Final = 0.50
CVRWATTS: Final = 1.0
CVRVARS: Final = 2.0

BAND: Final = ("vminpu", "vmaxpu", "vlowpu")
BAND_KEYS: Final = (
    Key("vminpu", NUMBER, "OpenDSS loads: below this |V| the model gives way to a ramp", "p.u.", VMINPU, POSITIVE),
    Key("vmaxpu", NUMBER, "OpenDSS loads: above this |V| the model is an admittance", "p.u.", VMAXPU, POSITIVE),
    Key(
        "vlowpu", NUMBER, "OpenDSS loads: at and below this |V| the load is its admittance", "p.u.", VLOWPU, NONNEGATIVE
    ),
)
CVR_KEYS: Final = (
    Key("cvrwatts", NUMBER, "OpenDSS model 4: P = p_kw V^cvrwatts in the band", "", CVRWATTS),
    Key("cvrvars", NUMBER, "OpenDSS model 4: Q = q_kvar V^cvrvars in the band", "", CVRVARS),
)
ZIPV: Final = ("zipv_z_p", "zipv_i_p", "zipv_p_p", "zipv_z_q", "zipv_i_q", "zipv_p_q", "zipv_vcutoff_pu")
ZIPV_KEYS: Final = (
    *(
        Key(name, NUMBER, f"OpenDSS model 8: the {part} share of {axis} (ZIPV's {n}th value)")
        for n, (name, part, axis) in enumerate(
            zip(ZIPV[:6], ("impedance", "current", "power") * 2, ("P",) * 3 + ("Q",) * 3, strict=True), start=1
        )
    ),
    Key(ZIPV[6], NUMBER, "OpenDSS model 8: |V| below which the load drops out, 0: none (ZIPV's 7th value)", "p.u."),
)


def _validate_of(name: str, required: tuple[str, ...]) -> Callable[[Mapping[str, Any], str], Iterator[CaseError]]:
    def validate(load: Mapping[str, Any], source: str) -> Iterator[CaseError]:
        yield from power_keys_given(load, source, name)
        for key in required:
            if load.get(key) is None:
                yield CaseError(
                    f"model: {name} takes {key} (OpenDSS refuses a ZIPV load without its seven values)",
                    source,
                    "loads",
                    load["id"],
                    key,
                )

    return validate


def _kind(name: str, doc: str, factors: Factors, keys: tuple[Key, ...], required: tuple[str, ...] = ()) -> LoadKind:
    parameters = tuple(key.name for key in keys)
    return LoadKind(
        name,
        doc,
        (*DRAWN_KEYS, *keys, LAG_KEY),
        parameters,
        _law_of(factors),
        _derivative_of(factors),
        _validate_of(name, required),
        (f"model: {name} takes {', '.join(required)}.",) if required else (),
        law_and_slope=_law_and_slope_of(factors),
    )


# OpenDSS's load model number -> its kind.
OPENDSS_LOAD_KINDS: Final[Mapping[int, LoadKind]] = {
    1: _kind("opendss_pq", "OpenDSS model 1: constant P and Q in the band", _constant_pq, BAND_KEYS),
    2: _kind("opendss_z", "OpenDSS model 2: constant impedance, S = (p_kw + j q_kvar) V^2", _constant_z, ()),
    3: _kind("opendss_motor", "OpenDSS model 3: constant P, Q = q_kvar V^2 in the band", _motor, BAND_KEYS),
    4: _kind(
        "opendss_cvr",
        "OpenDSS model 4: P = p_kw V^cvrwatts, Q = q_kvar V^cvrvars in the band",
        _cvr,
        (*BAND_KEYS, *CVR_KEYS),
    ),
    5: _kind(
        "opendss_i", "OpenDSS model 5: constant current, S = (p_kw + j q_kvar) V in the band", _constant_i, BAND_KEYS
    ),
    6: _kind("opendss_fixed_q", "OpenDSS model 6: constant P, Q = q_kvar in the band", _fixed_q, BAND_KEYS),
    7: _kind("opendss_fixed_qz", "OpenDSS model 7: constant P in the band, Q = q_kvar V^2", _fixed_qz, BAND_KEYS),
    8: _kind(
        "opendss_zipv",
        "OpenDSS model 8: ZIPV, z V^2 + i V + p per axis, with a drop-out",
        _zipv,
        (*BAND_KEYS, *ZIPV_KEYS),
        ZIPV,
    ),
}
