"""What every load kind that draws power by a law has, face by face.

A load kind is its law, (P, Q) drawn as plain arithmetic of (|V|, nu, p, q, its parameters),
so that the same function evaluates numpy arrays (Newton, the operating point, the scan) and
CasADi symbols (the EOPF, the time domain), with one written derivative for Newton (checked
against central differences of the law in tests/test_kinds.py). The other faces follow from
the law:

- time domain (``dynamics.builder``): an admittance state that follows the admittance drawing
  the law's power with a lag (``time_constant_s``), an impedance to fast changes;
- equilibrium (``dynamics.operating_point``): that admittance at the power flow's voltage;
- scan (``scan.network``): the same admittance at the operating point, the load as the time
  domain has it above its lag's bandwidth.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Final

from mgflow import elements
from mgflow.case.keys import NUMBER, POSITIVE, Key
from mgflow.errors import CaseError

# The lag of power loads and pq sources in the time-domain models, chosen by mgflow: the
# default of their time_constant_s (absent there, as it applies to power loads only).
POWER_LAG_S: Final = 0.02


@dataclass(frozen=True)
class LoadKind:
    name: str  # its loads[].model
    doc: str  # its law, for the schema's model key
    keys: tuple[Key, ...]  # the loads table's keys it reads
    parameters: tuple[str, ...]  # the PowerLoads columns its law takes after (|V|, nu, p, q)
    law: Callable[..., tuple[Any, Any]]  # (P, Q) drawn, p.u.
    derivative: Callable[..., tuple[Any, Any, Any, Any]]  # (dP/d|V|, dQ/d|V|, dP/dnu, dQ/dnu)
    validate: Callable[[Mapping[str, Any], str], Iterator[CaseError]]  # its rows' cross-key rules
    rules: tuple[str, ...] = ()  # those rules in words, for the schema's docs
    # (P, Q, dP/d|V|, dQ/d|V|) in one evaluation, what the phase Newton needs of the law: a
    # law whose value and slope share their work evaluates it once (OpenDSS's banded models:
    # the band's switch once, not twice), the others are ``apart``
    law_and_slope: Callable[..., tuple[Any, Any, Any, Any]] = field(kw_only=True)

    def admittance(self, v_abs: Any, v_abs2: Any, nu: Any, p_pu: Any, q_pu: Any, *parameters: Any) -> elements.Pair:
        """(G, B) drawing the law's power at |V| = v_abs (v_abs2 = |V|^2 as the caller has it):
        the time-domain stamp's target, the equilibrium's state and the scan's load."""
        return elements.power_admittance(v_abs2, *self.law(v_abs, nu, p_pu, q_pu, *parameters))


def apart(
    law: Callable[..., tuple[Any, Any]], derivative: Callable[..., tuple[Any, Any, Any, Any]]
) -> Callable[..., tuple[Any, Any, Any, Any]]:
    """A kind's law_and_slope from its law and its derivative, evaluated one after the other."""

    def law_and_slope(v_abs: Any, nu: Any, p_pu: Any, q_pu: Any, *parameters: Any) -> tuple[Any, Any, Any, Any]:
        p, q = law(v_abs, nu, p_pu, q_pu, *parameters)
        dp, dq, _, _ = derivative(v_abs, nu, p_pu, q_pu, *parameters)
        return p, q, dp, dq

    return law_and_slope


# The keys of a load drawing p_kw, q_kvar at 1 p.u. and f*, and its lag in the time domain.
DRAWN_KEYS: Final = (
    Key("p_kw", NUMBER, "active power at 1 p.u. and f*", "kW"),
    Key("q_kvar", NUMBER, "reactive power at 1 p.u. and f*", "kvar"),
)
LAG_KEY: Final = Key(
    "time_constant_s",
    NUMBER,
    "power loads, time-domain models: the load is an admittance that follows P and Q with "
    f"this lag, an impedance to fast changes (default {POWER_LAG_S:g}, chosen by mgflow)",
    "s",
    sign=POSITIVE,
)


def power_keys_given(load: Mapping[str, Any], source: str, model: str) -> Iterator[CaseError]:
    """A load named by its model draws a power: p_kw and/or q_kvar."""
    if load.get("model") is not None and load.get("p_kw") is None and load.get("q_kvar") is None:
        yield CaseError(f"model: {model} takes p_kw and/or q_kvar", source, "loads", load["id"], "p_kw")
