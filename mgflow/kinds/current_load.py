"""The constant-current load, ZIP's 'I' part: ``model: current``.

p_kw and q_kvar are drawn at 1 p.u.; the current I = conj(S / V) keeps its magnitude and its
angle to the voltage, so the power follows |V|: P = p_kw |V|, Q = q_kvar |V|, at any frequency.
The exponential load with alpha = beta = 1 and kpf = kqf = 0 has the same law (the tests'
second implementation), but a current load says what it is and takes none of their keys.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from mgflow.errors import CaseError
from mgflow.kinds.base import DRAWN_KEYS, LAG_KEY, LoadKind, apart, power_keys_given

NAME = "current"
# The exponential load's keys, which a current load's law does not read.
_NOT_ITS = ("alpha", "beta", "kpf", "kqf")


def law(v_pu: Any, nu: Any, p_pu: Any, q_pu: Any) -> tuple[Any, Any]:
    """(P, Q) drawn: |I| = |S| / |V| held at its value at 1 p.u."""
    return p_pu * v_pu, q_pu * v_pu


def derivative(v_pu: Any, nu: Any, p_pu: Any, q_pu: Any) -> tuple[Any, Any, Any, Any]:
    """(dP/dV, dQ/dV, dP/dnu, dQ/dnu) of ``law``."""
    return p_pu, q_pu, 0.0 * p_pu, 0.0 * q_pu


def validate(load: Mapping[str, Any], source: str) -> Iterator[CaseError]:
    yield from power_keys_given(load, source, NAME)
    for key in _NOT_ITS:
        if load.get(key) not in (None, 0.0):
            yield CaseError(
                f"{key} is the power load's (model: power); a current load draws P = p_kw |V|, Q = q_kvar |V|",
                source,
                "loads",
                load["id"],
                key,
            )


KIND = LoadKind(
    NAME,
    "constant current, P = p_kw V, Q = q_kvar V",
    (*DRAWN_KEYS, LAG_KEY),
    (),
    law,
    derivative,
    validate,
    (
        "model: current takes p_kw and/or q_kvar (drawn at 1 p.u.; time_constant_s as a power load's) "
        "and none of alpha, beta, kpf, kqf.",
    ),
    law_and_slope=apart(law, derivative),
)
