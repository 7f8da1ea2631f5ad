"""What every source kind (``sources[].kind``, a source that is not a grid-forming unit) has.

A source kind is what it holds (its node's |V|; its angle and with it the frequency) and what
it injects where it holds nothing (a fixed P, Q): the power flow's node roles and fixed
injections, the EOPF's, and whether the time domain and the scan take it as a voltage source
(``fixes_v``) or as a current source following its power with a lag (``time_constant_s``).

Its time-domain faces (``mgflow.dynamics.builder`` calls them in the order the model is
built, each source in its row's order, so that the model's states and sums come in one
order): ``voltage``, the voltage it holds at its node (a constant or a state), called with
the nodes; ``current``, the current it drives into the network, stamped with the network's
elements; ``control``, its (P, Q) and frequency outputs and the states of its own control,
stamped after the units (it reads the current its node leaves). Its equilibrium faces
(``mgflow.dynamics.operating_point``): ``injected``, the current its rows drive at given node
voltages, and ``equilibrium``, its states there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mgflow.kinds.stamp import Phasor, Site, StampContext, StampTables, States

Q_LIMIT_KEYS = ("q_min_kvar", "q_max_kvar")

# (tables, network, row, time or None: the stationary frame's time) -> its node's voltage
Voltage = Callable[[StampTables, Any, int, Any], Phasor | None]
# (node voltages, p_pu, q_pu) of its rows, numpy -> the currents they drive, None: none
Injected = Callable[[Any, Any, Any], Any]


@dataclass(frozen=True)
class SourceKind:
    name: str  # its sources[].kind
    doc: str
    keys: tuple[str, ...]  # the sources table's keys it reads (the others are errors on its rows)
    required: tuple[str, ...]  # of which these must be given
    fixes_v: bool  # holds its node's |V|: a voltage source in the time domain and the scan
    fixes_angle: bool  # holds its node's angle, and the frequency at omega* (a stiff grid)
    # (P, Q) it injects in the power flow from its p_kw, q_kvar in p.u. (nan where not given)
    injection: Callable[[Any, Any], tuple[Any, Any]]
    studies: frozenset[str]  # the studies that take it (mgflow.kinds.line_models' names)
    voltage: Voltage  # its node's voltage in the time domain; None where it holds none
    current: Callable[[StampTables, StampContext, int], None]  # its current into the network
    # (P, Q) it delivers and its frequency in p.u. (None: it sets none), after the units
    control: Callable[[StampTables, StampContext, int], tuple[Any, Any, Any | None]]
    injected: Injected
    equilibrium: Callable[[Site, complex], States]  # its states, given the current it drives
    # The kind it becomes held at a reactive limit (MATPOWER's enforce_q_lims), None: no limits
    held_at_q_limit: str | None = None

    @property
    def q_limited(self) -> bool:
        """It reads reactive limits (reported, and enforced by ``solve_with_q_limits``)."""
        return any(key in self.keys for key in Q_LIMIT_KEYS)


def holds_no_voltage(t: StampTables, net: Any, s: int, time: Any) -> Phasor | None:
    """A current source: its node's voltage is the network's."""
    return None


def drives_no_current(t: StampTables, c: StampContext, s: int) -> None:
    """A voltage source: its current is what the network leaves at its node."""


def drives_none(v: Any, p_pu: Any, q_pu: Any) -> Any:
    return None


def delivered(t: StampTables, c: StampContext, s: int) -> tuple[Any, Any]:
    """(P, Q) that a source holding its node's voltage delivers: what the network draws there."""
    node = int(c.net.sources.node[s])
    p_pu, q_pu = c.v[node].power_with(t.outflow[node])
    return p_pu, q_pu
