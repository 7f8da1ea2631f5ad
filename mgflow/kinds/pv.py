"""The pv source (``kind: pv``): injects p_kw and holds |V| at v_pu; its Q is an outcome.

In the time domain it holds |V| at an angle delta, a state turning at its own frequency,
which a PI on its P error sets (``p_control``): omega_s = omega* + kp (p_set - P) + ki xi,
xi' = p_set - P; so in steady state it delivers p_set at the network's frequency."""

from __future__ import annotations

from typing import Any

import numpy as np

from mgflow.kinds import line_models
from mgflow.kinds.source_base import SourceKind, delivered, drives_no_current, drives_none
from mgflow.kinds.stamp import Phasor, Site, StampContext, StampTables, States


def injection(p_pu: Any, q_pu: Any) -> tuple[Any, Any]:
    return p_pu, 0.0


def voltage(t: StampTables, net: Any, s: int, time: Any) -> Phasor:
    """|V| held at v_pu, at the angle of its state ``<id>.delta``."""
    delta = t.x.add(f"{net.sources.ids[s]}.delta")
    return t.polar(net.sources.v_pu[s], delta)


def control(t: StampTables, c: StampContext, s: int) -> tuple[Any, Any, Any]:
    """Its frequency from the PI on its P error; delta turns at it, relative to the frame."""
    src, omega, src_id = c.net.sources, c.omega, c.net.sources.ids[s]
    p_pu, q_pu = delivered(t, c, s)
    xi_s = t.x.add(f"{src_id}.xi")
    error = src.p_pu[s] - p_pu
    omega_s = omega + c.dyn.source_kp[s] * error + c.dyn.source_ki[s] * xi_s
    t.set_rhs(f"{src_id}.delta", omega_s - omega * c.frame)
    t.set_rhs(f"{src_id}.xi", error)
    return p_pu, q_pu, omega_s / omega


def equilibrium(site: Site, current: complex) -> States:
    """delta at its node's angle; xi holding the frequency at nu with no P error."""
    return {
        f"{site.id}.delta": float(np.angle(site.v)),
        f"{site.id}.xi": site.omega_rad_s * (site.nu - 1.0) / site.dyn.source_ki[site.row],
    }


KIND = SourceKind(
    "pv",
    "fixes P and |V|",
    ("p_kw", "v_pu", "q_min_kvar", "q_max_kvar", "p_control"),
    ("p_kw", "v_pu"),
    fixes_v=True,
    fixes_angle=False,
    injection=injection,
    studies=line_models.ALL_STUDIES,
    voltage=voltage,
    current=drives_no_current,
    control=control,
    injected=drives_none,
    equilibrium=equilibrium,
    held_at_q_limit="pq",
)
