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
final taps.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from mgflow.dss import DssCircuit, DssObject
from mgflow.errors import ConvergenceError
from mgflow.phase.transformer import winding_ends
from mgflow.unbalanced.dss_branches import transformer_model, transformer_stamp
from mgflow.unbalanced.dss_values import integer, real, text, unit_voltage_v, unmapped, value_of
from mgflow.unbalanced.from_dss import DssSolution, solve_dss
from mgflow.unbalanced.newton import GROUND


@dataclass(frozen=True)
class Regulator:
    """One RegControl: its transformer, the winding it watches and the one it taps (0-based)."""

    name: str
    transformer: DssObject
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
class RegulatorState:
    """A regulator's final tap, its control voltage (V on the PT's secondary) and its iterations."""

    name: str
    transformer: str
    tap_pu: float
    v_control_v: float


@dataclass(frozen=True)
class RegulatedSolution:
    solution: DssSolution
    taps: Mapping[str, tuple[float, ...]]
    regulators: tuple[RegulatorState, ...]
    control_iterations: int


def _per_winding(obj: DssObject, prop: str, k: int) -> float:
    value = value_of(obj, prop)
    picked = value[k] if isinstance(value, tuple) else value
    assert isinstance(picked, (int, float)), (obj.full_name, prop, picked)
    return float(picked)


def _pt_phase(obj: DssObject) -> int | str:
    raw = text(obj, "PTPhase", "1").lower()
    return raw if raw in ("max", "min") else int(raw) - 1


def regulator(obj: DssObject, circuit: DssCircuit) -> Regulator:
    key = next((k for k in ("Reversible", "Bus", "VLimit") if obj.props.get(k) not in (None, False)), None)
    if key is not None:
        raise unmapped(obj, "reversible, remote-bus and vlimit regulators are not modelled", key)
    xf = circuit.get("Transformer", text(obj, "Transformer"))
    winding = integer(obj, "Winding") - 1
    tap_winding = int(real(obj, "TapWinding", float(winding + 1))) - 1
    lo, hi = _per_winding(xf, "MinTap", tap_winding), _per_winding(xf, "MaxTap", tap_winding)
    return Regulator(
        obj.name, xf, winding, tap_winding, real(obj, "VReg"), real(obj, "Band"), real(obj, "PTRatio"),
        real(obj, "CTPrim"), complex(real(obj, "R"), real(obj, "X")), real(obj, "Delay"),
        integer(obj, "MaxTapChange"), _pt_phase(obj), (hi - lo) / _per_winding(xf, "NumTaps", tap_winding), lo, hi,
    )  # fmt: skip


def _control_voltage_v(
    reg: Regulator, circuit: DssCircuit, sol: DssSolution, taps: Mapping[str, tuple[float, ...]]
) -> float:
    """|V_winding / PT + (R + jX) I / CTprim| at the regulator's phase (RegControl.Sample)."""
    t = transformer_model(reg.transformer, circuit, taps.get(reg.transformer.name.lower()))
    stamp = transformer_stamp(reg.transformer, circuit, sol.network.nodes, taps)
    nodes = np.asarray(stamp.nodes)
    v_cond = np.where(nodes == GROUND, 0.0, sol.solution.v[np.maximum(nodes, 0)])
    refs = winding_ends(t)
    across = np.array([v_cond[r[2 * reg.winding]] - v_cond[r[2 * reg.winding + 1]] for r in refs])
    if reg.pt_phase == "max":
        phase = int(np.argmax(np.abs(across)))
    elif reg.pt_phase == "min":
        phase = int(np.argmin(np.abs(across)))
    else:
        assert isinstance(reg.pt_phase, int)
        phase = min(reg.pt_phase, len(refs) - 1)
    current_a = (stamp.yprim_s @ v_cond)[reg.winding * t.n_conductors + phase]
    return float(abs(across[phase] / reg.pt_ratio + reg.ldc_ohm * current_a / reg.ct_primary_a))


def _asked_change_pu(reg: Regulator, circuit: DssCircuit, v_control_v: float) -> float | None:
    """The tap change the regulator asks for (p.u., a whole number of steps); None in band."""
    if abs(reg.vreg_v - v_control_v) <= reg.band_v / 2.0:
        return None
    w = reg.transformer
    n, conn = integer(w, "Phases"), str(value_of(w, "Conn")[reg.winding])  # type: ignore[index]
    base_v = unit_voltage_v(_per_winding(w, "kV", reg.winding), n, conn)
    steps = round((reg.vreg_v - v_control_v) * reg.pt_ratio / base_v / reg.step_pu)
    return (-steps if reg.tap_winding != reg.winding else steps) * reg.step_pu


def _moved_tap(reg: Regulator, tap: float, change_pu: float) -> float:
    """RegControl's AtLeastOneTap: 70 % of the change, at least one step, at most maxtapchange."""
    n = min(max(math.trunc(0.7 * abs(change_pu) / reg.step_pu), 1), reg.max_tap_change)
    return min(max(tap + math.copysign(n * reg.step_pu, change_pu), reg.min_tap_pu), reg.max_tap_pu)


def _can_move(reg: Regulator, tap: float, change_pu: float) -> bool:
    return tap < reg.max_tap_pu if change_pu > 0.0 else tap > reg.min_tap_pu


def _script_taps(reg: Regulator) -> tuple[float, ...]:
    n_w = integer(reg.transformer, "Windings")
    return tuple(_per_winding(reg.transformer, "Tap", k) for k in range(n_w))


def _state(reg: Regulator, taps: Mapping[str, tuple[float, ...]], v_control_v: float) -> RegulatorState:
    return RegulatorState(
        reg.name, reg.transformer.name, taps[reg.transformer.name.lower()][reg.tap_winding], v_control_v
    )


Taps = dict[str, tuple[float, ...]]  # transformer (lower-case) -> each winding's tap


def _sample(regs: list[Regulator], circuit: DssCircuit, v_control: Mapping[str, float], taps: Taps,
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
        tap = taps[r.transformer.name.lower()][r.tap_winding]
        if change != 0.0 and r.name not in queued and _can_move(r, tap, change):
            queued[r.name] = r.delay_s
    return asked


def _act(regs: list[Regulator], asked: Mapping[str, float], taps: Taps, queued: dict[str, float]) -> None:
    """The actions due first, each regulator's tap moved by AtLeastOneTap (DoNearestActions)."""
    due = min(queued.values())
    for r in regs:
        if queued.get(r.name) != due:
            continue
        del queued[r.name]
        change = asked.get(r.name, 0.0)
        if change != 0.0:
            key = r.transformer.name.lower()
            old = taps[key]
            taps[key] = (*old[: r.tap_winding], _moved_tap(r, old[r.tap_winding], change), *old[r.tap_winding + 1 :])


def solve_regulated(circuit: DssCircuit, max_control_iter: int = 30) -> RegulatedSolution:
    """The power flow with every enabled RegControl's static loop run to its end."""
    enabled = (o for o in circuit.of_class("RegControl") if o.enabled and integer(o, "MaxTapChange") > 0)
    regs = [regulator(o, circuit) for o in enabled]
    taps: Taps = {r.transformer.name.lower(): _script_taps(r) for r in regs}
    queued: dict[str, float] = {}  # regulator -> the time its action is due
    for iteration in range(1, max_control_iter + 1):
        sol = solve_dss(circuit, taps)
        v_control = {r.name: _control_voltage_v(r, circuit, sol, taps) for r in regs}
        asked = _sample(regs, circuit, v_control, taps, queued)
        if not queued:
            states = tuple(_state(r, taps, v_control[r.name]) for r in regs)
            return RegulatedSolution(sol, dict(taps), states, iteration)
        _act(regs, asked, taps, queued)
    raise ConvergenceError(f"the regulators' control loop did not settle in {max_control_iter} iterations",
                           iterations=max_control_iter)  # fmt: skip
