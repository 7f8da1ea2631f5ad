"""The power load: exponential in the voltage, linear in the frequency (thesis eq. 2.50-2.51).

P = p_kw V^alpha (1 + kpf (nu - 1)), Q = q_kvar V^beta (1 + kqf (nu - 1)); alpha = beta = 0 is
constant power, 2 constant impedance. ``model: power``, or no model where p_kw/q_kvar is given.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from mgflow.case.keys import NUMBER, Key
from mgflow.errors import CaseError
from mgflow.kinds.base import DRAWN_KEYS, LAG_KEY, LoadKind, apart, power_keys_given

NAME = "power"


def law(v_pu: Any, nu: Any, p_pu: Any, q_pu: Any, alpha: Any, beta: Any, kpf: Any, kqf: Any) -> tuple[Any, Any]:
    """(P, Q) drawn, thesis eq. 2.50-2.51."""
    return p_pu * v_pu**alpha * (1.0 + kpf * (nu - 1.0)), q_pu * v_pu**beta * (1.0 + kqf * (nu - 1.0))


def derivative(
    v_pu: Any, nu: Any, p_pu: Any, q_pu: Any, alpha: Any, beta: Any, kpf: Any, kqf: Any
) -> tuple[Any, Any, Any, Any]:
    """(dP/dV, dQ/dV, dP/dnu, dQ/dnu) of ``law``."""
    fp = 1.0 + kpf * (nu - 1.0)
    fq = 1.0 + kqf * (nu - 1.0)
    return (
        p_pu * alpha * v_pu ** (alpha - 1.0) * fp,
        q_pu * beta * v_pu ** (beta - 1.0) * fq,
        p_pu * v_pu**alpha * kpf,
        q_pu * v_pu**beta * kqf,
    )


PARAMETERS = ("alpha", "beta", "kpf", "kqf")
KEYS = (
    *DRAWN_KEYS,
    Key("alpha", NUMBER, "voltage exponent of P: P = p_kw V^alpha (1 + kpf df)", "", 0.0),
    Key("beta", NUMBER, "voltage exponent of Q: Q = q_kvar V^beta (1 + kqf df)", "", 0.0),
    Key("kpf", NUMBER, "frequency sensitivity of P, per p.u. of (f - f*)/f*", "", 0.0),
    Key("kqf", NUMBER, "frequency sensitivity of Q, per p.u. of (f - f*)/f*", "", 0.0),
    LAG_KEY,
)


def validate(load: Mapping[str, Any], source: str) -> Iterator[CaseError]:
    yield from power_keys_given(load, source, NAME)


KIND = LoadKind(
    NAME,
    "P = p_kw V^alpha (1 + kpf df), Q likewise with beta, kqf",
    KEYS,
    PARAMETERS,
    law,
    derivative,
    validate,
    law_and_slope=apart(law, derivative),
)
