"""The ZIP load: shares of constant impedance, current and power, for P and for Q: ``model: zip``.

P = p_kw (zip_z_p V^2 + zip_i_p V + zip_p_p), Q = q_kvar (zip_z_q V^2 + zip_i_q V + zip_p_q), at
every voltage and frequency (no band: OpenDSS's ZIPV, model 8, is this law inside its vminpu-
vmaxpu band with its cut-off off). Each axis's shares sum to 1, so that the load draws p_kw,
q_kvar at 1 p.u.; a share may be negative (fits to measured loads give such).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any, Final

from mgflow.case.keys import NUMBER, Key
from mgflow.errors import CaseError
from mgflow.kinds.base import DRAWN_KEYS, LAG_KEY, LoadKind, apart, power_keys_given

NAME = "zip"
SUM_TOL: Final = 1e-9  # how far each axis's shares may sum from 1
PARAMETERS: Final = ("zip_z_p", "zip_i_p", "zip_p_p", "zip_z_q", "zip_i_q", "zip_p_q")
_PARTS = ("impedance (V^2)", "current (V)", "power (1)")


def law(
    v_pu: Any, nu: Any, p_pu: Any, q_pu: Any, z_p: Any, i_p: Any, pp: Any, z_q: Any, i_q: Any, pq: Any
) -> tuple[Any, Any]:
    """(P, Q) drawn: each axis the sum of its shares' laws."""
    return p_pu * (z_p * v_pu * v_pu + i_p * v_pu + pp), q_pu * (z_q * v_pu * v_pu + i_q * v_pu + pq)


def derivative(
    v_pu: Any, nu: Any, p_pu: Any, q_pu: Any, z_p: Any, i_p: Any, pp: Any, z_q: Any, i_q: Any, pq: Any
) -> tuple[Any, Any, Any, Any]:
    """(dP/dV, dQ/dV, dP/dnu, dQ/dnu) of ``law``."""
    return p_pu * (2.0 * z_p * v_pu + i_p), q_pu * (2.0 * z_q * v_pu + i_q), 0.0 * p_pu, 0.0 * q_pu


KEYS: Final = (
    *DRAWN_KEYS,
    *(
        Key(name, NUMBER, f"ZIP load: the constant-{part} share of {axis}; {axis}'s three shares sum to 1")
        for name, part, axis in zip(PARAMETERS, _PARTS * 2, ("P",) * 3 + ("Q",) * 3, strict=True)
    ),
    LAG_KEY,
)


def _shares(load: Mapping[str, Any], source: str) -> Iterator[CaseError]:
    """Every share given, each axis's summing to 1."""
    missing = [key for key in PARAMETERS if load.get(key) is None]
    for key in missing:
        yield CaseError(f"model: {NAME} takes {key} (the six shares: {', '.join(PARAMETERS)})",
                        source, "loads", load["id"], key)  # fmt: skip
    for axis, keys in (("P", PARAMETERS[:3]), ("Q", PARAMETERS[3:])):
        if any(key in missing for key in keys):
            continue
        total = sum(float(load[key]) for key in keys)
        if abs(total - 1.0) > SUM_TOL:
            message = f"{' + '.join(keys)} = {total:.12g}: the shares of {axis} sum to 1 (within {SUM_TOL:g})"
            yield CaseError(message, source, "loads", load["id"], keys[0])


def validate(load: Mapping[str, Any], source: str) -> Iterator[CaseError]:
    yield from power_keys_given(load, source, NAME)
    yield from _shares(load, source)


KIND = LoadKind(
    NAME,
    "ZIP, P = p_kw (zip_z_p V^2 + zip_i_p V + zip_p_p), Q likewise with the zip_*_q shares",
    KEYS,
    PARAMETERS,
    law,
    derivative,
    validate,
    (f"model: {NAME} takes the six shares {', '.join(PARAMETERS)}; P's three sum to 1, and Q's.",),
    law_and_slope=apart(law, derivative),
)
