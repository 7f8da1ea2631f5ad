"""Events of a simulation, read from YAML and applied to the model's parameters and states.

```yaml
events:
  - {t_s: 0.5, load: L4, p_kw: 20, q_kvar: 10}   # a power load's new P and/or Q
  - {t_s: 0.5, load: L6, scale: 1.5}             # any load scaled (impedance: its admittance)
  - {t_s: 1.0, disconnect: DG5}                  # the unit trips: its breaker opens
  - {t_s: 1.5, secondary: off}                   # secondary control off (or on)
  - {t_s: 0.2, inject: B3, i_pu: 0.001, f_hz: 300, phase_deg: 0}
    # a sinusoidal current source into a node from then on: peak i_pu (p.u. of the node's
    # base current), stationary frequency f_hz (negative: negative sequence), phase_deg its
    # angle in the model's frame at t_s; i_pu 0 ends it
```
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mgflow import kinds
from mgflow.case.reader import parse_number
from mgflow.case.yamlfile import load_yaml
from mgflow.dynamics.model import Model
from mgflow.dynamics.operating_point import project_invariants
from mgflow.errors import CaseError
from mgflow.network import FloatArray

_KEYS = {
    "load": {"t_s", "load", "p_kw", "q_kvar", "scale"},
    "disconnect": {"t_s", "disconnect"},
    "secondary": {"t_s", "secondary"},
    "inject": {"t_s", "inject", "i_pu", "f_hz", "phase_deg"},
}


@dataclass(frozen=True)
class Event:
    t_s: float
    kind: str  # load, disconnect, secondary, inject
    target: str  # load id, unit id, "on"/"off", or node id
    values: dict[str, float] = field(default_factory=dict)
    source: str = "<memory>"  # the events file, for messages

    def describe(self) -> str:
        if self.kind == "load":
            what = ", ".join(f"{k} {v:g}" for k, v in self.values.items())
            return f"t = {self.t_s:g} s: load {self.target} -> {what}"
        if self.kind == "disconnect":
            return f"t = {self.t_s:g} s: unit {self.target} disconnected"
        if self.kind == "inject":
            v = self.values
            return (
                f"t = {self.t_s:g} s: current {v['i_pu']:g} p.u. at {v['f_hz']:g} Hz "
                f"({v.get('phase_deg', 0.0):g} deg) into {self.target}"
            )
        return f"t = {self.t_s:g} s: secondary control {self.target}"


def read_events(path: str | Path) -> list[Event]:
    source = str(path)
    data = load_yaml(Path(path), "the events file", source)
    rows = data.get("events") if isinstance(data, Mapping) else data
    if not isinstance(rows, Sequence) or isinstance(rows, str):
        raise CaseError("expected a list of events under 'events:'", source, "events")
    return [_event(row, f"#{k}", source) for k, row in enumerate(rows, start=1)]


def _event(row: Any, label: str, source: str) -> Event:
    if not isinstance(row, Mapping):
        raise CaseError("expected a mapping such as {t_s: 0.5, load: L4, p_kw: 20}", source, "events", label)
    kinds = [kind for kind in _KEYS if kind in row]
    if len(kinds) != 1:
        raise CaseError("an event needs exactly one of load, disconnect, secondary, inject", source, "events", label)
    kind = kinds[0]
    unknown = sorted(set(map(str, row)) - _KEYS[kind])
    if unknown:
        raise CaseError(
            f"unknown key for a {kind} event (expected {', '.join(sorted(_KEYS[kind]))})", source, "events", label,
            unknown[0],
        )  # fmt: skip
    t = _number(row, "t_s", label, source)
    if t < 0.0:
        raise CaseError("the event time must be >= 0", source, "events", label, "t_s")
    target = str(row[kind])
    values: dict[str, float] = {}
    if kind == "load":
        values = {key: _number(row, key, label, source) for key in ("p_kw", "q_kvar", "scale") if key in row}
        if not values:
            raise CaseError("a load event needs p_kw, q_kvar or scale", source, "events", label)
        if "scale" in values and len(values) > 1:
            raise CaseError("give either scale or p_kw/q_kvar", source, "events", label, "scale")
    if kind == "inject":
        missing = [key for key in ("i_pu", "f_hz") if key not in row]
        if missing:
            raise CaseError(f"an inject event needs {' and '.join(missing)}", source, "events", label, missing[0])
        values = {key: _number(row, key, label, source) for key in ("i_pu", "f_hz", "phase_deg") if key in row}
    if kind == "secondary" and target not in ("on", "off"):
        raise CaseError(f"expected on or off, got {target!r}", source, "events", label, "secondary")
    return Event(t, kind, target, values, source)


def _number(row: Mapping[str, Any], key: str, label: str, source: str) -> float:
    value = parse_number(row.get(key))
    if value is None or not math.isfinite(value):
        raise CaseError(f"expected a finite number, got {row.get(key)!r}", source, "events", label, key)
    return value


def check_events(model: Model, events: Sequence[Event]) -> None:
    """Every event names an element the model has, with a change that applies to it, and
    something is left to set the voltage and frequency after the last trip."""
    net = model.net
    forming = any(kind.fixes_v for kind in kinds.source_kinds(net.sources.kind))
    holders = "/".join(kinds.voltage_holders())
    tripped: set[str] = set()
    for event in sorted(events, key=lambda e: e.t_s):
        if event.kind == "disconnect":
            tripped.add(event.target)
            if not forming and set(net.units.ids) <= tripped:
                raise CaseError(
                    f"t = {event.t_s:g} s: with {event.target} disconnected no grid-forming unit or {holders} "
                    "source is left: nothing would set the network's voltage and frequency",
                    event.source,
                    "events",
                    None,
                    "disconnect",
                )
    power, impedance = set(net.power_loads.ids), set(net.impedance_loads.ids)
    for k, event in enumerate(events, start=1):
        label = f"#{k}"
        source = event.source
        if event.kind == "load":
            if event.target not in power | impedance:
                raise CaseError(f"no load {event.target!r} in the case", source, "events", label, "load")
            if event.target in impedance and "scale" not in event.values:
                raise CaseError(
                    f"{event.target} is an impedance load: give scale (its admittance factor)", source, "events", label
                )
        if event.kind == "disconnect" and event.target not in net.units.ids:
            raise CaseError(f"no unit {event.target!r} in the case", source, "events", label, "disconnect")
        if event.kind == "secondary" and net.secondary is None:
            raise CaseError("the case has no secondary control", source, "events", label, "secondary")
        if event.kind == "inject" and f"{event.target}.inj.f_hz" not in model.parameter_index:
            raise CaseError(
                f"the model was built without a current source at {event.target}: "
                "build_model(case, injected=injected_nodes(events))",
                source,
                "events",
                label,
                "inject",
            )


def injected_nodes(events: Sequence[Event]) -> tuple[str, ...]:
    """The nodes the events inject into, each once, for ``build_model(..., injected=)``."""
    return tuple(dict.fromkeys(e.target for e in events if e.kind == "inject"))


def apply_event(model: Model, event: Event, x: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(x, p) just after the event."""
    x, p = x.copy(), p.copy()
    pi = model.parameter_index
    kw = 1e3 / model.net.s_base_va
    if event.kind == "load":
        if "scale" in event.values:
            for key in (f"{event.target}.p_pu", f"{event.target}.q_pu", f"{event.target}.scale"):
                if key in pi:
                    p[pi[key]] *= event.values["scale"]
        for key, name in (("p_kw", "p_pu"), ("q_kvar", "q_pu")):
            if key in event.values:
                p[pi[f"{event.target}.{name}"]] = event.values[key] * kw
    elif event.kind == "disconnect":
        units = model.net.units.ids
        u = units.index(event.target)
        p[pi[f"{event.target}.connected"]] = 0.0
        x[model.unit_current_states[u]] = 0.0
        # The inductors' flux redistributes so that Kirchhoff's law still holds where only
        # inductive branches meet; every unit already off keeps its zeros.
        off = [k for k, unit in enumerate(units) if p[pi[f"{unit}.connected"]] == 0.0]
        held = np.concatenate([model.unit_states[k] for k in off])
        x = project_invariants(model, x, held)
    elif event.kind == "inject":
        v = event.values
        si = model.state_index
        y = v["i_pu"] * np.exp(1j * np.radians(v.get("phase_deg", 0.0)))
        columns = np.array([si[f"{event.target}.inj.d"], si[f"{event.target}.inj.q"]], dtype=np.int64)
        x[columns] = y.real, y.imag
        p[pi[f"{event.target}.inj.f_hz"]] = v["f_hz"]
        # A current source cannot step into a node where only inductors meet: their
        # currents take the step (the flux redistributes), with the source held.
        x = project_invariants(model, x, columns)
    else:
        p[pi["secondary.on"]] = 1.0 if event.target == "on" else 0.0
    return x, p
