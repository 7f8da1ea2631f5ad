"""What a kind's time-domain stamp and its equilibrium see of the model being built.

The stamps write into the builder's tables and read its context (``mgflow.dynamics.builder``),
whose phasors are pairs of CasADi expressions; the kinds are imported by the power flow,
which must not import CasADi, so they see those objects through the protocols below and
build phasors through the tables (``complex``, ``polar``) rather than by importing them. A
phasor (``Phasor``) has ``re``, ``im``, ``+``, ``-``, ``*``, ``j()``, ``abs()``, ``abs2()``,
``rotated(angle)`` and ``power_with(current)`` (``mgflow.dynamics.complex_sx.Cx``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, TypeAlias

Phasor: TypeAlias = Any  # mgflow.dynamics.complex_sx.Cx, kept out of the power flow's imports


class Symbols(Protocol):
    def add(self, name: str) -> Any: ...

    def add_complex(self, name: str) -> Phasor: ...


class StampTables(Protocol):
    """What a stamp writes: new symbols, each state's derivative, Kirchhoff's currents."""

    @property
    def x(self) -> Symbols: ...  # the states

    @property
    def outflow(self) -> list[Phasor]: ...  # per node, the current leaving it

    def set_rhs(self, name: str, value: Any) -> None: ...

    def current_into(self, node: int, name: str, i: Phasor, di: Phasor) -> None: ...

    def complex(self, re: Any, im: Any) -> Phasor: ...

    def polar(self, magnitude: Any, angle_rad: Any) -> Phasor: ...


class StampContext(Protocol):
    """What a stamp reads, complete before the first stamp runs."""

    @property
    def net(self) -> Any: ...  # mgflow.network.Network

    @property
    def dyn(self) -> Any: ...  # mgflow.dynamics.parameters.Dynamics

    @property
    def v(self) -> list[Phasor]: ...  # per node, its voltage

    @property
    def frame(self) -> Any: ...  # the frame's speed, p.u. (0 in the stationary frame)

    @property
    def omega(self) -> float: ...  # omega*, rad/s


@dataclass(frozen=True)
class Site:
    """One element of a table as its equilibrium face reads it: its row, id and node voltage
    at the equilibrium, the network's frequency there and the time-domain data."""

    row: int
    id: str
    v: complex  # its node's voltage, p.u.
    nu: float  # the network's frequency, p.u.
    omega_rad_s: float  # omega*
    dyn: Any  # mgflow.dynamics.parameters.Dynamics


# The states of an element at an equilibrium: name -> value; a complex value is a phasor
# state's pair (<name>.d, <name>.q), a real one a scalar state.
States: TypeAlias = dict[str, complex | float]
