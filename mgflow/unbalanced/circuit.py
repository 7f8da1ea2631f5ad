"""A phase-coordinate circuit as typed elements, before any node is numbered.

What an OpenDSS script (``from_dss.phase_circuit``) or a YAML case describes: each branch is a
``mgflow.phase`` model (its laws: Yprim at a frequency and its d/df) with the conductors of each
of its terminals; each load or grid-feeding unit is a load kind (``mgflow.kinds``) drawn over
pieces between two nodes; each regulator names the transformer whose tap it moves. The circuit
is read once; ``build.build_network`` numbers its nodes and stamps it, and a control loop
changes taps on the circuit (``with_taps``) and re-stamps only the transformers it moved.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

from mgflow.kinds.base import LoadKind
from mgflow.kinds.unit_base import UnitKind
from mgflow.phase import Capacitor, LineGeometry, LineMatrices, Reactor, ReactorMatrix, Transformer, Vsource
from mgflow.phase.shunts import CapacitorBank, CapacitorMatrix

BranchModel = (
    Vsource | LineMatrices | LineGeometry | Transformer | Capacitor | CapacitorBank | CapacitorMatrix
    | Reactor | ReactorMatrix
)  # fmt: skip
Node = tuple[str, int]  # (bus, conductor number); conductor 0 is the earth
Taps = Mapping[str, tuple[float, ...]]  # transformer name (lower-case) -> each winding's tap


@dataclass(frozen=True)
class Terminal:
    """The node number each of a terminal's conductors lands on (0: the earth), in the order of
    the element's model's conductors."""

    bus: str
    conductors: tuple[int, ...]


@dataclass(frozen=True)
class XfmrCode:
    """The code a transformer took its data from (OpenDSS's XfmrCode, a case's xfmrcodes row):
    its name and its data as a transformer of its own, so that a case written from the circuit
    names the code and gives on the row only what differs from it."""

    name: str
    model: Transformer


@dataclass(frozen=True)
class Branch:
    """An element stamped by its primitive admittance: ``name`` as OpenDSS names it
    (``Line.650632``), the model, the terminals in the model's order; a line's length (km, as
    the script's units give it) places its buses along the feeder; ``defined`` is named in errors."""

    name: str
    model: BranchModel
    terminals: tuple[Terminal, ...]
    length_km: float | None = None
    defined: str = ""  # where: a script's file and line, a case's table and row
    xfmrcode: XfmrCode | None = None  # a transformer's code, where it named one


@dataclass(frozen=True)
class Piece:
    """One unit of a load or a grid-feeding source: its kind's law of |V_from - V_to| with the
    power (W, var; a source's negative) it draws at its base voltage."""

    node_from: Node
    node_to: Node
    p_w: float
    q_var: float


@dataclass(frozen=True)
class Injection:
    """A load, generator or PV system: its pieces (one per phase or pair of phases), each drawing
    ``kind``'s law on ``v_base_v`` with the kind's ``parameters``."""

    name: str
    kind: LoadKind
    v_base_v: float
    parameters: tuple[float, ...]
    pieces: tuple[Piece, ...]
    defined: str = ""  # where: a script's file and line, a case's table and row


@dataclass(frozen=True)
class Regulator:
    """A step-voltage regulator's control (OpenDSS's RegControl): the transformer it taps, the
    winding it watches and the one it taps (0-based), and its settings."""

    name: str
    transformer: str  # the branch's name without its class, lower-case
    winding: int
    tap_winding: int
    vreg_v: float
    band_v: float
    pt_ratio: float
    ct_primary_a: float
    ldc_ohm: complex  # R + jX of the compensator, in volts per CT-secondary ampere as OpenDSS reads them
    delay_s: float
    max_tap_change: int
    pt_phase: int | str  # 0-based phase, or "max" / "min"
    step_pu: float
    min_tap_pu: float
    max_tap_pu: float


@dataclass(frozen=True)
class GridFormingUnit:
    """A grid-forming inverter on a bus's three phase conductors (a, b, c in its terminal's
    order), controlled by a unit kind (``mgflow.kinds``: droop, hierarchical) on its total
    three-phase P and on the positive-sequence magnitude of its node, as the balanced dgs table
    gives them (``v_base_v`` line to line, the base of v_set and of kq); to the negative and zero
    sequences it presents ``y2_s`` and ``y0_s``."""

    name: str
    terminal: Terminal
    kind: UnitKind
    v_base_v: float
    kp_rad_s_w: float
    kq_v_var: float
    p_set_w: float = 0.0
    q_set_var: float = 0.0
    v_set_pu: float = 1.0
    controller: int = -1  # the secondary's voltage controller driving it, -1 for none
    y2_s: complex = 0j
    y0_s: complex = 0j
    defined: str = ""
    # what the case gives beyond the power flow's laws (its filter, gains, capacity), as written,
    # for a case written back (y2_s is their face here)
    kept: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SecondaryControl:
    """The secondary control of an island of hierarchical units: frequency restoration on the
    positive-sequence angle of ``frequency_bus`` (gain ``ki_w``, its reference angle), voltage
    restoration holding each restored bus's positive-sequence magnitude at its v_ref (one
    voltage controller a bus, driving the units that name it)."""

    frequency_bus: tuple[str, tuple[int, int, int]]
    ki_w: float
    angle0_rad: float
    restored: tuple[tuple[str, tuple[int, int, int]], ...] = ()
    v_ref_pu: tuple[float, ...] = ()
    written: Mapping[str, Any] = field(default_factory=dict)  # the section as the case gives it


@dataclass(frozen=True)
class PhaseCircuit:
    """A circuit's elements, its frequency and its listed voltage bases (kV line to line).
    ``source`` is the file errors name; ``notes`` what the circuit leaves as written."""

    name: str
    source: str
    base_frequency_hz: float
    voltage_bases_kv: tuple[float, ...]
    branches: tuple[Branch, ...]
    injections: tuple[Injection, ...] = ()
    regulators: tuple[Regulator, ...] = ()
    notes: tuple[str, ...] = ()
    units: tuple[GridFormingUnit, ...] = ()
    secondary: SecondaryControl | None = None

    @cached_property
    def _transformers(self) -> dict[str, int]:
        """Each transformer branch's index by its lower-case name without the class."""
        return {
            b.name.partition(".")[2].lower(): k for k, b in enumerate(self.branches) if isinstance(b.model, Transformer)
        }

    def transformer(self, name: str) -> tuple[int, Transformer]:
        """The index and model of the transformer branch ``name`` (any case)."""
        k = self._transformers[name.lower()]
        model = self.branches[k].model
        assert isinstance(model, Transformer)
        return k, model

    def taps(self) -> dict[str, tuple[float, ...]]:
        """Each regulated transformer's present taps, by its lower-case name."""
        return {
            r.transformer: tuple(w.tap_pu for w in self.transformer(r.transformer)[1].windings) for r in self.regulators
        }

    def with_taps(self, taps: Taps) -> PhaseCircuit:
        """The circuit with the named transformers' windings at ``taps`` (one per winding)."""
        branches = list(self.branches)
        for name, tap in taps.items():
            k, t = self.transformer(name)
            if tuple(tap) == tuple(w.tap_pu for w in t.windings):
                continue
            windings = tuple(replace(w, tap_pu=x) for w, x in zip(t.windings, tap, strict=True))
            branches[k] = replace(branches[k], model=replace(t, windings=windings))
        return replace(self, branches=tuple(branches))
