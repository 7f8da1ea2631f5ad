"""OpenDSS's RegControl in its static control mode, on the phase network (RegControl.pas's
Sample and DoPendingAction, Solution.pas's control loop, ControlQueue's DoNearestActions).

Each control iteration solves the power flow at the present taps, then samples every regulator:
its control voltage is the monitored winding's voltage across phase ``ptphase`` over the PT
ratio plus the line-drop compensator's (R + jX) I / CTprim (I into that winding's terminal); out
of the band |vreg - V| > band / 2, the change it asks for is round(boost PT / V_base / step)
steps (the winding's tap step (maxtap - mintap) / numtaps, V_base its unit voltage), and it queues
an action ``delay`` seconds ahead unless one is queued already or its tap is at the limit in that
direction; back in band it withdraws it. Then only the actions due first are carried out, each
moving its tap by 70 % of the change asked for (at least one step, at most ``maxtapchange``),
clamped to [mintap, maxtap]. The loop ends when nothing is queued; the last power flow is at the
final taps. Each iteration re-stamps only the transformers whose taps moved.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from mgflow.errors import ConvergenceError
from mgflow.phase.transformer import WindingConnection, winding_ends
from mgflow.phase.transforms import unit_voltage_v
from mgflow.unbalanced.allocation import collector_paused
from mgflow.unbalanced.build import NetworkSolution, PhaseNetwork, build_network, solve_network, with_taps
from mgflow.unbalanced.circuit import PhaseCircuit, Regulator


@dataclass(frozen=True)
class RegulatorState:
    """A regulator's final tap and its control voltage (V on the PT's secondary)."""

    name: str
    transformer: str
    tap_pu: float
    v_control_v: float


@dataclass(frozen=True)
class RegulatedSolution:
    solution: NetworkSolution
    taps: Mapping[str, tuple[float, ...]]
    regulators: tuple[RegulatorState, ...]
    control_iterations: int


@dataclass(frozen=True)
class _Sensor:
    """What a regulator reads, fixed through its loop (taps change the Yprim, not the wiring): its
    transformer's branch, the node of each of its conductors (GROUND: index -1, the earth's zero
    appended to V) and, per phase, the conductors of the monitored winding's two ends."""

    reg: Regulator
    branch: int
    nodes: np.ndarray
    ends: np.ndarray  # (phases, 2)
    n_conductors: int


def _sensor(reg: Regulator, network: PhaseNetwork) -> _Sensor:
    k, t = network.circuit.transformer(reg.transformer)
    ends = [(r[2 * reg.winding], r[2 * reg.winding + 1]) for r in winding_ends(t)]
    return _Sensor(reg, k, np.asarray(network.stamps[k].nodes), np.array(ends, dtype=np.int64), t.n_conductors)


def _control_voltage_v(sensor: _Sensor, network: PhaseNetwork, v_ground: np.ndarray) -> float:
    """|V_winding / PT + (R + jX) I / CTprim| at the regulator's phase (RegControl.Sample);
    ``v_ground``: the node voltages with the earth's zero appended."""
    reg = sensor.reg
    v_cond = v_ground[sensor.nodes]
    across = v_cond[sensor.ends[:, 0]] - v_cond[sensor.ends[:, 1]]
    if reg.pt_phase == "max":
        phase = int(np.argmax(np.abs(across)))
    elif reg.pt_phase == "min":
        phase = int(np.argmin(np.abs(across)))
    else:
        assert isinstance(reg.pt_phase, int)
        phase = min(reg.pt_phase, len(across) - 1)
    current_a = (network.stamps[sensor.branch].yprim_s @ v_cond)[reg.winding * sensor.n_conductors + phase]
    return float(abs(across[phase] / reg.pt_ratio + reg.ldc_ohm * current_a / reg.ct_primary_a))


def _asked_change_pu(reg: Regulator, circuit: PhaseCircuit, v_control_v: float) -> float | None:
    """The tap change the regulator asks for (p.u., a whole number of steps); None in band."""
    if abs(reg.vreg_v - v_control_v) <= reg.band_v / 2.0:
        return None
    _, t = circuit.transformer(reg.transformer)
    w = t.windings[reg.winding]
    base_v = unit_voltage_v(w.kv, t.n_phases, w.conn is WindingConnection.WYE)
    steps = round((reg.vreg_v - v_control_v) * reg.pt_ratio / base_v / reg.step_pu)
    return (-steps if reg.tap_winding != reg.winding else steps) * reg.step_pu


def _moved_tap(reg: Regulator, tap: float, change_pu: float) -> float:
    """RegControl's AtLeastOneTap: 70 % of the change, at least one step, at most maxtapchange."""
    n = min(max(math.trunc(0.7 * abs(change_pu) / reg.step_pu), 1), reg.max_tap_change)
    return min(max(tap + math.copysign(n * reg.step_pu, change_pu), reg.min_tap_pu), reg.max_tap_pu)


def _can_move(reg: Regulator, tap: float, change_pu: float) -> bool:
    return tap < reg.max_tap_pu if change_pu > 0.0 else tap > reg.min_tap_pu


def _state(reg: Regulator, taps: Mapping[str, tuple[float, ...]], v_control_v: float) -> RegulatorState:
    return RegulatorState(reg.name, reg.transformer, taps[reg.transformer][reg.tap_winding], v_control_v)


Taps = dict[str, tuple[float, ...]]  # transformer (lower-case) -> each winding's tap


def _sample(regs: tuple[Regulator, ...], circuit: PhaseCircuit, v_control: Mapping[str, float], taps: Taps,
            queued: dict[str, float]) -> dict[str, float]:  # fmt: skip
    """Each regulator out of band: the change it asks for, its action queued ``delay`` ahead where
    none is and its tap can move that way; one back in band withdraws its action (Sample)."""
    asked: dict[str, float] = {}
    for r in regs:
        change = _asked_change_pu(r, circuit, v_control[r.name])
        if change is None:
            queued.pop(r.name, None)
            continue
        asked[r.name] = change
        tap = taps[r.transformer][r.tap_winding]
        if change != 0.0 and r.name not in queued and _can_move(r, tap, change):
            queued[r.name] = r.delay_s
    return asked


def _act(regs: tuple[Regulator, ...], asked: Mapping[str, float], taps: Taps, queued: dict[str, float]) -> None:
    """The actions due first, each regulator's tap moved by AtLeastOneTap (DoNearestActions)."""
    due = min(queued.values())
    for r in regs:
        if queued.get(r.name) != due:
            continue
        del queued[r.name]
        change = asked.get(r.name, 0.0)
        if change != 0.0:
            old = taps[r.transformer]
            taps[r.transformer] = (
                *old[: r.tap_winding],
                _moved_tap(r, old[r.tap_winding], change),
                *old[r.tap_winding + 1 :],
            )


def _next_start(sol: NetworkSolution) -> np.ndarray | None:
    """The next control iteration's start: this solution where the Newton keeps factorizations
    (from it, IEEE 123's later iterations take one factorization and the no-load solve is saved);
    else None, the no-load start."""
    pattern = sol.solution.pattern
    return sol.solution.v if pattern is not None and pattern.chords else None


def solve_regulated(circuit: PhaseCircuit, max_control_iter: int = 30) -> RegulatedSolution:
    """The power flow with every regulator's static loop run to its end."""
    with collector_paused():
        return _solve_regulated(circuit, max_control_iter)


def _solve_regulated(circuit: PhaseCircuit, max_control_iter: int) -> RegulatedSolution:
    regs = circuit.regulators
    taps: Taps = circuit.taps()
    queued: dict[str, float] = {}  # regulator -> the time its action is due
    network = build_network(circuit)
    sensors = [_sensor(r, network) for r in regs]
    sol = solve_network(network)
    for iteration in range(1, max_control_iter + 1):
        v_ground = np.append(sol.solution.v, 0.0)
        v_control = {s.reg.name: _control_voltage_v(s, sol.network, v_ground) for s in sensors}
        asked = _sample(regs, circuit, v_control, taps, queued)
        if not queued:
            states = tuple(_state(r, taps, v_control[r.name]) for r in regs)
            return RegulatedSolution(sol, dict(taps), states, iteration)
        _act(regs, asked, taps, queued)
        network = with_taps(network, taps, _next_start(sol))
        sol = solve_network(network, pattern=sol.solution.pattern)
    raise ConvergenceError(f"the regulators' control loop did not settle in {max_control_iter} iterations",
                           iterations=max_control_iter)  # fmt: skip
