"""Integrate the averaged model with IDAS (variable-order BDF, exact Jacobian) across events."""

from __future__ import annotations

import itertools
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from mgflow import defaults
from mgflow.case.model import Case
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.events import Event, apply_event, check_events, injected_nodes
from mgflow.dynamics.model import Model
from mgflow.dynamics.operating_point import accurate_power_flow, flat_point, power_flow_point
from mgflow.errors import CaseError, ConvergenceError
from mgflow.network import FloatArray
from mgflow.pf.result import rating_warnings
from mgflow.results import FileContent, KeyedTable, ResultMethods, columns_csv

if TYPE_CHECKING:
    import pandas as pd

_IDAS_FLAGS = {
    "IDA_CONV_FAIL": "IDA_CONV_FAIL: the Newton corrector failed at the smallest step",
    "IDA_ERR_FAIL": "IDA_ERR_FAIL: the error test failed at the smallest step",
    "IDA_TOO_MUCH_WORK": "IDA_TOO_MUCH_WORK: max_steps reached",
}
DEFAULT_RTOL = defaults.SIMULATE_RTOL
DEFAULT_ATOL = 1e-10
# BDF2 is A-stable; at orders 3-5 lightly damped fast modes went numerically unstable once
# the steps grew at steady state (seen after 30 s of hierarchical_12bus).
MAX_ORDER = 2


@dataclass(frozen=True)
class Simulation(ResultMethods):
    """A completed run (a failed one raises ``ConvergenceError``): ``table()`` is the time
    series of timeseries.csv, the ``units`` table the final P and Q of every unit and
    source, ``x``, ``z``, ``p`` the last state, algebraic variables and parameters."""

    model: Model
    time_s: FloatArray
    outputs: FloatArray  # (time, output)
    x: FloatArray
    z: FloatArray
    p: FloatArray
    steps: int
    init: str  # pf | flat | given
    connected: FloatArray  # (time, unit): 1 while the unit is connected, 0 once tripped
    events: list[Event] = field(default_factory=list)
    timings_s: Mapping[str, float] = field(default_factory=dict)

    status = "completed"

    @property
    def wall_s(self) -> float:
        return sum(self.timings_s.values())

    @property
    def t_end_s(self) -> float:
        return float(self.time_s[-1])

    def column(self, name: str) -> FloatArray:
        return self.outputs[:, self.model.output_index[name]]

    def table(self) -> dict[str, FloatArray]:
        """The time series in the units of the case: frequency in Hz, voltages in p.u. and
        degrees (the power flow's reference), unit and source powers in kW and kvar, and the
        current of each injected source in p.u. and degrees (in the voltages' frame). The
        filter node of a unit behind a feeder has no voltage once the unit is tripped (NaN:
        the model freezes its capacitor, whose value is no voltage of the network)."""
        net = self.model.net
        kw = net.s_base_va / 1e3
        f_hz = float(net.case.base["f_hz"])
        columns: dict[str, FloatArray] = {"time_s": self.time_s, "frequency_hz": self.column("nu") * f_hz}
        off_at = self._disconnected_nodes()
        for k, node in enumerate(net.node_ids):
            v = self.column(f"{node}.v_d") + 1j * self.column(f"{node}.v_q")
            v = np.where(off_at.get(k, False), np.nan, v)
            columns[f"{node}.v_pu"] = np.abs(v)
            columns[f"{node}.angle_deg"] = np.degrees(np.angle(v))
        for element in (*net.units.ids, *net.sources.ids):
            columns[f"{element}.p_kw"] = self.column(f"{element}.p_pu") * kw
            columns[f"{element}.q_kvar"] = self.column(f"{element}.q_pu") * kw
        for node in net.node_ids:
            if f"{node}.inj_d" in self.model.output_index:  # a current source's, in the same frame
                i = self.column(f"{node}.inj_d") + 1j * self.column(f"{node}.inj_q")
                columns[f"{node}.inj_pu"] = np.abs(i)
                columns[f"{node}.inj_angle_deg"] = np.degrees(np.angle(i))
        return columns

    def _disconnected_nodes(self) -> dict[int, np.ndarray]:
        """Per filter node of a unit with a feeder, the rows where that unit is tripped."""
        net = self.model.net
        return {int(node): self.connected[:, u] == 0.0 for u, node in enumerate(net.units.node) if node >= net.n_bus}

    def units(self) -> KeyedTable:
        """The final P and Q of every unit and source, and whether it is still connected."""
        net = self.model.net
        kw = net.s_base_va / 1e3
        ids = [*net.units.ids, *net.sources.ids]
        on = [bool(flag) for flag in self.connected[-1]] + [True] * len(net.sources.ids)
        return KeyedTable(
            {
                "id": ids,
                "p_kw": [float(self.column(f"{e}.p_pu")[-1] * kw) for e in ids],
                "q_kvar": [float(self.column(f"{e}.q_pu")[-1] * kw) for e in ids],
                "connected": on,
            }
        )

    def warnings(self) -> list[str]:
        """Each connected unit above its rating at the end, as ``solve`` warns."""
        net = self.model.net
        kw = net.s_base_va / 1e3
        ids = net.units.ids
        s_pu = np.array([np.hypot(self.column(f"{u}.p_pu")[-1], self.column(f"{u}.q_pu")[-1]) for u in ids])
        on = self.connected[-1] != 0.0
        return [f"at the end, {w}" for w in rating_warnings(ids, np.where(on, s_pu, 0.0), net.units.s_max_pu, kw)]

    def tables(self) -> Mapping[str, KeyedTable]:
        return {"units": self.units()}

    def to_dict(self) -> dict[str, Any]:
        """What ``mgflow simulate --json`` prints."""
        model = self.model
        frequency = self.column("nu") * float(model.net.case.base["f_hz"])
        final = self.units()
        return {
            "case": model.net.case.name,
            "status": self.status,
            "t_end_s": self.t_end_s,
            "init": self.init,
            "steps": self.steps,
            "wall_s": self.wall_s,
            "states": model.n_x,
            "algebraic": model.n_z,
            "events": [e.describe() for e in self.events],
            "frequency_hz": {
                "min": float(np.min(frequency)),
                "max": float(np.max(frequency)),
                "final": float(frequency[-1]),
            },
            "max_derivative_pu_s": float(np.max(np.abs(model.derivatives(self.x, self.z, self.p)[0]))),
            "units": {dg: {k: final[dg][k] for k in ("p_kw", "q_kvar", "connected")} for dg in model.net.units.ids},
            "warnings": self.warnings(),
            "timings_s": dict(self.timings_s),
        }

    def to_frames(self) -> dict[str, pd.DataFrame]:
        import pandas as pd

        return {**super().to_frames(), "timeseries": pd.DataFrame(self.table())}

    def files(self) -> Mapping[str, FileContent]:
        """timeseries.csv: ``table()``."""
        return {"timeseries.csv": columns_csv(self.table())}


def check_events_keep_voltages(
    model: Model, events: Sequence[Event], x: FloatArray, z: FloatArray, p: FloatArray
) -> None:
    """Before integrating: refuse an event after which a node's voltage is left to no
    element (a load removed where only inductors meet: they would be in series, which the
    model built with the load as a node's element does not reduce), naming it."""
    for event in events:
        x, p = apply_event(model, event, x, p)
        lost = model.undetermined(x, z, p)
        if lost:
            raise CaseError(
                f"{event.describe()}: leaves {', '.join(lost)} to no element (a node where only inductors meet "
                "needs one to ground): scale the load to a small positive value, or give the node a capacitance "
                "(a line's c_uf)",
                event.source,
                "events",
            )


def initial_point(model: Model, init: str) -> tuple[FloatArray, FloatArray]:
    if init == "pf":
        return power_flow_point(model, accurate_power_flow(model.net.case))
    if init == "flat":
        x, z = flat_point(model)
        return x, model.solve_algebraic(x, z, model.p_nominal)
    raise ValueError(f"init must be pf or flat, got {init!r}")


def _integrator(model: Model, duration_s: float, count: int, rtol: float, atol: float, max_steps: int) -> Any:
    """IDAS from t = 0 over ``duration_s`` with ``count`` output intervals, built once per
    model: the model is autonomous, so one integrator serves every segment of that length
    (building one costs about what integrating a quiet second of the 12-bus model does, and
    a run's segments, one per second and per event, mostly share their length). The
    derivatives at the start of a segment differ from call to call and IDAS takes them
    only as an option of the integrator, so IDACalcIC computes them; the algebraic
    variables it starts from are already consistent (Model.solve_algebraic), which keeps
    it to one Newton step. Starting from zero derivatives instead fails the error test at
    the smallest step after a unit trip."""
    key = ("idas", round(duration_s, 12), count, rtol, atol, max_steps)
    cache = model.built
    if key not in cache:
        options: dict[str, Any] = {
            "abstol": atol,
            "reltol": rtol,
            "max_num_steps": max_steps,
            "calc_ic": True,
            "max_order": MAX_ORDER,
        }
        grid = np.linspace(0.0, duration_s, count + 1)
        cache[key] = ca.integrator("sim", "idas", model.dae, 0.0, grid, options)
    return cache[key]


def _outputs_at(model: Model, points: int) -> Any:
    """The model's outputs evaluated at ``points`` points at once, built once per count."""
    key = ("outputs", points)
    if key not in model.built:
        model.built[key] = model.outputs.map(points)
    return model.built[key]


def _gave_up(
    model: Model, p: FloatArray, message: str, span_s: tuple[float, float], rtol: float, max_steps: int
) -> ConvergenceError:
    """Why IDAS stopped, and which of its two usual causes the model points to: a solution
    that grows (an unstable operating point) or steps kept short for accuracy (a fast, lightly
    damped oscillation resolved at rtol), told apart by the modes where they are the run's
    (the case's parameters, a model small enough to check)."""
    from mgflow.dynamics.modes import operating_point_modes

    t0, t1 = span_s
    flag = re.search(r'returned "(\w+)"', message)
    reason = _IDAS_FLAGS.get(flag.group(1), flag.group(1)) if flag else message
    if flag and flag.group(1) == "IDA_TOO_MUCH_WORK":
        # IDAS prints the time it reached, but does not return it: the budget bounds the step.
        reason += f", {max_steps} steps averaging under {(t1 - t0) / max_steps:.2g} s"
    head = f"the integrator gave up between t = {t0:g} s and {t1:g} s ({reason})"
    accuracy = f"or the steps are short for accuracy, resolving a fast oscillation at rtol {rtol:g}"
    if model.n_x > MODES_CHECK_MAX_STATES or not np.array_equal(p, model.p_nominal):
        return ConvergenceError(f"{head}: either the solution grows without bound (see mgflow modes) {accuracy}")
    modes = operating_point_modes(build_model(model.net.case, model.net) if model.probes else model)
    if modes.status == "unstable":
        return ConvergenceError(
            f"{head}: the operating point is unstable (rightmost mode {modes.max_real_part:.4g} 1/s, see mgflow "
            "modes), and a solution that grows without bound ends this way"
        )
    light = [k for k in range(len(modes.eigenvalues)) if modes.damping_ratio[k] < 0.1]
    fastest = max(light, key=lambda k: modes.frequency_hz[k], default=None)
    resonance = "" if fastest is None else f" (its fastest lightly damped mode: {modes.frequency_hz[fastest]:.0f} Hz)"
    return ConvergenceError(
        f"{head}: the operating point is {modes.status} (mgflow modes), so the steps are short for accuracy, "
        f"resolving a fast oscillation that the start excites{resonance} at rtol {rtol:g}: a looser rtol "
        "(mgflow simulate --rtol) or a larger max_steps (the Python API's simulate) gets through"
    )


def _trip_step(model: Model, event: Event) -> list[str]:
    """A unit behind a feeder at a bus without capacitance: its trip is a step of that bus's
    voltage, physical in the model. The voltage there is algebraic, set by the currents that
    meet there; the feeder's is cut at once (where only inductors meet, the others take the
    step, ``project_invariants``), and the lines' currents rebuild the voltage within a
    fraction of a millisecond (0.1 ms at hierarchical_12bus's B9): one output row shows it."""
    net = model.net
    node = int(net.units.node[net.units.ids.index(event.target)])
    br = net.branches
    feeder = np.flatnonzero((br.f == node) | (br.t == node))
    buses = {int(k) for b in feeder for k in (br.f[b], br.t[b]) if k != node}
    return [
        f"{net.node_ids[k]} has no capacitance: at {event.target}'s trip its voltage steps with the feeder's current, "
        "cut at once, and the lines' currents rebuild it within a fraction of a millisecond (one output row shows it)"
        for k in sorted(buses)
        if model.node_kind[k] in ("algebraic", "inductive")
    ]


MODES_CHECK_MAX_STATES = 2000  # the stability of a power-flow start is checked below this size


def simulation_notes(model: Model, events: Sequence[Event], t_end_s: float, init: str) -> list[str]:
    """What a user should know before a run: events past its end, a trip of the unit that
    carries a droop island's frame, and an unstable start (an integrator keeps an exact
    equilibrium, even an unstable one, until an event disturbs it)."""
    from mgflow.dynamics.modes import operating_point_modes

    net = model.net
    notes = []
    for event in events:
        if event.t_s >= t_end_s:
            notes.append(f"not applied, after --t-end: {event.describe()}")
        if event.kind == "disconnect" and event.t_s < t_end_s:
            notes += _trip_step(model, event)
        if event.kind == "disconnect" and not net.frequency_fixed and event.target == net.units.ids[0]:
            notes.append(
                f"{event.target} carries the frame of this droop island; after it trips the angles turn at the "
                "difference of the frequencies"
            )
    if init == "pf" and model.n_x <= MODES_CHECK_MAX_STATES:
        # A current source's own rotation is no mode of the microgrid: the case's model alone.
        modes = operating_point_modes(build_model(net.case, net) if model.probes else model)
        if modes.status == "unstable":
            notes.append(
                f"the operating point is unstable (rightmost mode {modes.max_real_part:.4g} 1/s): the simulation "
                "stays there only until an event disturbs it"
            )
    return notes


def simulate(
    case_or_model: Case | Model,
    t_end_s: float,
    *,
    events: Sequence[Event] = (),
    init: str = defaults.SIMULATE_INIT,
    x0: FloatArray | None = None,
    z0: FloatArray | None = None,
    p0: FloatArray | None = None,
    dt_out_s: float = defaults.SIMULATE_DT_OUT_S,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_steps: int = 200_000,
    segment_s: float = 1.0,
    on_progress: Callable[[float, int], None] | None = None,
) -> Simulation:
    """Simulate from t = 0 to t_end_s. Outputs every dt_out_s and on both sides of every event
    (two rows at the event time). The integration restarts at every event and every
    ``segment_s``, where ``on_progress(t, steps so far)`` is called."""
    start = time.perf_counter()
    model = (
        case_or_model
        if isinstance(case_or_model, Model)
        else build_model(case_or_model, injected=injected_nodes(events))
    )
    check_events(model, events)
    if x0 is None:
        x, z = initial_point(model, init)
    else:
        x, z = x0.copy(), (z0.copy() if z0 is not None else np.zeros(model.n_z))
        init = "given"
    prepared = time.perf_counter()
    p = (p0 if p0 is not None else model.p_nominal).copy()
    ordered = sorted((e for e in events if e.t_s < t_end_s), key=lambda e: e.t_s)
    times: list[FloatArray] = []
    connected: list[FloatArray] = []
    on_columns = np.array([model.parameter_index[f"{u}.connected"] for u in model.net.units.ids], dtype=np.int64)
    outs: list[FloatArray] = []
    steps = 0
    pending = list(ordered)
    check_events_keep_voltages(model, ordered, x, z, p)
    for t0, t1 in itertools.pairwise(_restarts(t_end_s, ordered, segment_s)):
        while pending and pending[0].t_s <= t0:
            x, p = apply_event(model, pending.pop(0), x, p)
        z = model.solve_algebraic(x, z, p)
        segment = _segment(model, x, z, p, (t0, t1), dt_out_s, (rtol, atol, max_steps))
        steps += segment.steps
        # A restart that is no event: its first row repeats the last one.
        rows = slice(1 if times and not any(abs(e.t_s - t0) < 1e-15 for e in ordered) else 0, None)
        times.append(segment.time_s[rows])
        outs.append(segment.outputs[rows])
        connected.append(np.tile(p[on_columns], (len(times[-1]), 1)))
        x, z = segment.x, segment.z
        if on_progress is not None:
            on_progress(t1, steps)
    return Simulation(
        model=model,
        time_s=np.concatenate(times),
        outputs=np.vstack(outs),
        connected=np.vstack(connected),
        x=x,
        z=z,
        p=p,
        steps=steps,
        init=init,
        events=ordered,
        timings_s={"model_and_start": prepared - start, "integrate": time.perf_counter() - prepared},
    )


def _restarts(t_end_s: float, ordered: Sequence[Event], segment_s: float) -> list[float]:
    """Where the integration starts again: 0, every event, every ``segment_s``, the end."""
    marks: list[float] = list(np.arange(segment_s, t_end_s, segment_s)) if segment_s > 0 else []
    return sorted({0.0, t_end_s, *(e.t_s for e in ordered), *(float(t) for t in marks)})


@dataclass(frozen=True)
class _Segment:
    """One integration between two restarts: its output rows, its end state, its steps."""

    time_s: FloatArray
    outputs: FloatArray  # (time, output)
    x: FloatArray
    z: FloatArray
    steps: int


def _segment(
    model: Model,
    x: FloatArray,
    z: FloatArray,
    p: FloatArray,
    span_s: tuple[float, float],
    dt_out_s: float,
    solver: tuple[float, float, int],
) -> _Segment:
    """IDAS from (x, z) over ``span_s`` with ``solver`` = (rtol, atol, max_steps)."""
    (t0, t1), (rtol, atol, max_steps) = span_s, solver
    count = max(round((t1 - t0) / dt_out_s), 1)
    integrator = _integrator(model, t1 - t0, count, rtol, atol, max_steps)
    try:
        result = integrator(x0=x, z0=z, p=p)
    except RuntimeError as error:
        raise _gave_up(model, p, str(error), (t0, t1), rtol, max_steps) from error
    xs = np.asarray(result["xf"], dtype=float)
    zs = np.asarray(result["zf"], dtype=float) if model.n_z else np.zeros((0, count + 1))
    xs = np.hstack([x[:, None], xs[:, 1:]])
    zs = np.hstack([z[:, None], zs[:, 1:]]) if model.n_z else zs
    outputs = np.asarray(_outputs_at(model, count + 1)(xs, zs, p), dtype=float).T
    steps = int(integrator.stats()["nsteps"])
    return _Segment(np.linspace(t0, t1, count + 1), outputs, xs[:, -1].copy(), zs[:, -1].copy(), steps)
