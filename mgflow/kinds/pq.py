"""The pq source (``kind: pq``, a grid-feeding inverter): injects p_kw and q_kvar at any
voltage; in the time domain a current source following conj(S / V) with a lag (as an
admittance it would be a negative resistance)."""

from __future__ import annotations

from typing import Any

from mgflow import elements
from mgflow.kinds import line_models
from mgflow.kinds.source_base import SourceKind, holds_no_voltage
from mgflow.kinds.stamp import Site, StampContext, StampTables, States


def injection(p_pu: Any, q_pu: Any) -> tuple[Any, Any]:
    return p_pu, q_pu


def current(t: StampTables, c: StampContext, s: int) -> None:
    """Its current state ``<id>.i`` into its node, following conj(S / V) with its lag."""
    src = c.net.sources
    node, name = int(src.node[s]), f"{src.ids[s]}.i"
    i = t.x.add_complex(name)
    target = t.complex(*elements.power_current(c.v[node].re, c.v[node].im, src.p_pu[s], src.q_pu[s]))
    t.current_into(node, name, i, (target - i) * (1.0 / c.dyn.source_time_constant_s[s]))


def control(t: StampTables, c: StampContext, s: int) -> tuple[Any, Any, None]:
    """Its set-points, whatever the voltage; it sets no frequency."""
    return c.net.sources.p_pu[s], c.net.sources.q_pu[s], None


def injected(v: Any, p_pu: Any, q_pu: Any) -> Any:
    """conj(S / V) at the node voltages v."""
    i_re, i_im = elements.power_current(v.real, v.imag, p_pu, q_pu)
    return i_re + 1j * i_im


def equilibrium(site: Site, current: complex) -> States:
    return {f"{site.id}.i": current}


KIND = SourceKind(
    "pq",
    "injects fixed P and Q",
    ("p_kw", "q_kvar", "time_constant_s"),
    ("p_kw", "q_kvar"),
    fixes_v=False,
    fixes_angle=False,
    injection=injection,
    studies=line_models.ALL_STUDIES,
    voltage=holds_no_voltage,
    current=current,
    control=control,
    injected=injected,
    equilibrium=equilibrium,
)
