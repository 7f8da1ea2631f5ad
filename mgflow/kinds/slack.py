"""The slack source (``kind: slack``): a stiff grid holding |V|, the angle and omega*; its P
and Q are what the network leaves over. In the time domain its voltage is a constant phasor
(turning at omega* in the stationary frame), with no state of its own."""

from __future__ import annotations

from typing import Any

import numpy as np

from mgflow.kinds import line_models
from mgflow.kinds.source_base import SourceKind, delivered, drives_no_current, drives_none
from mgflow.kinds.stamp import Phasor, Site, StampContext, StampTables, States


def injection(p_pu: Any, q_pu: Any) -> tuple[Any, Any]:
    """Nothing fixed: its power is an outcome."""
    return 0.0, 0.0


def voltage(t: StampTables, net: Any, s: int, time: Any) -> Phasor:
    src = net.sources
    fixed = src.v_pu[s] * np.exp(1j * src.angle_rad[s])
    held = t.complex(float(fixed.real), float(fixed.imag))
    return held if time is None else held.rotated(net.omega_nom_rad_s * time)


def control(t: StampTables, c: StampContext, s: int) -> tuple[Any, Any, Any]:
    """What the network draws, at omega*."""
    return (*delivered(t, c, s), 1.0)


def equilibrium(site: Site, current: complex) -> States:
    return {}


KIND = SourceKind(
    "slack",
    "fixes |V| and angle",
    ("v_pu", "angle_deg"),
    (),
    fixes_v=True,
    fixes_angle=True,
    injection=injection,
    studies=line_models.ALL_STUDIES,
    voltage=voltage,
    current=drives_no_current,
    control=control,
    injected=drives_none,
    equilibrium=equilibrium,
)
