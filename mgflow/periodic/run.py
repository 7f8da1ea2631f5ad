"""``mgflow.pss``: the periodic steady state of a case with its converters' switching, from
the power flow (thesis ch. 4), from N integrated cycles, or from the flat start."""

from __future__ import annotations

import dataclasses
import math
import os
import re
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse

from mgflow import defaults
from mgflow.bounds import PSS_CARRIER_STEPS, PSS_CYCLES, PSS_STATE_STEPS
from mgflow.case.model import Case
from mgflow.converters import Bridges, check_modulation, read_bridges
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.model import Model
from mgflow.dynamics.modes import Reduction, reduced_state_matrix, reduction, state_matrix
from mgflow.dynamics.operating_point import accurate_power_flow, flat_point, power_flow_point
from mgflow.errors import CaseError, ConvergenceError
from mgflow.network import FloatArray, Network, compile_network
from mgflow.periodic.compiled import VM, cache_dir, compile_functions, compiler_flags
from mgflow.periodic.interleaved import MARGIN, Sampling, lock_drift_s, locked_sampling
from mgflow.periodic.methods import METHODS, Method
from mgflow.periodic.methods.base import Machinery
from mgflow.periodic.period_map import (
    Ode,
    PeriodFunctions,
    build_period_functions,
    carrier_steps,
    half_period,
    ode_of,
)
from mgflow.periodic.result import Orbit, PssResult, orbit_tables, waveform_columns
from mgflow.periodic.shooting import NewtonReport, ShootingProblem, Tangent
from mgflow.periodic.steps import BLOCK
from mgflow.periodic.tasks import Executor, Library, executor
from mgflow.report.progress import Progress, notice

DEFAULT_TOL_PU = defaults.PSS_TOL_PU
MAX_WORKERS = 8  # threads for blocks of Phi V
STEP_TIMES_FASTEST_RATE = 0.25
MAX_LOCK_REBUILDS = 4
DEFAULT_MAX_CYCLES = PSS_CYCLES.default  # brute force's and --init cycles:N's cap


@dataclass(frozen=True)
class _Base:
    """What does not depend on where the carriers sample: the models at the power flow, the
    ODE, the reduction, the averaged monodromy and the step bound."""

    net: Network
    bridges: Bridges
    synchronous: Model
    model: Model
    ode: Ode
    x_pf: FloatArray
    reduction: Reduction
    monodromy: FloatArray
    max_step_s: float
    build_s: float


@dataclass(frozen=True)
class Prepared:
    """A case's period map, built and compiled, and what its first Newton step needs. The
    caller owns it: ``prepare(case)`` makes one, ``pss(prepared)`` solves on it (``pss(case)``
    makes its own), ``relocked(prepared, x)`` builds the map anew at another lock and leaves
    this one as it is. Nothing is kept between calls but the compiled libraries (on disk by
    the hash of their code, and loaded once a process)."""

    case: Case
    base: _Base
    model: Model
    bridges: Bridges
    ode: Ode
    functions: PeriodFunctions
    compiled: dict[str, Any]
    problem: ShootingProblem
    sampling: Sampling | None  # where the units sample when the carriers are interleaved or locked
    x_pf: FloatArray  # with the held samples when the carriers are interleaved
    x_flat: FloatArray
    state_names: tuple[str, ...]  # the model's, then the held samples'
    timings_s: dict[str, float]
    libraries: dict[str, Library]  # compiled functions by role, more added as methods need them


@dataclass(frozen=True)
class MapCaps:
    """The largest period map built (``mgflow.bounds``): RK4 steps of a carrier period
    where a bridge switches, and a period's steps times its states."""

    carrier_steps: int = PSS_CARRIER_STEPS.default
    state_steps: int = PSS_STATE_STEPS.default


DEFAULT_CAPS = MapCaps()


def prepare(case: Case, lock_at: FloatArray | None = None, caps: MapCaps = DEFAULT_CAPS) -> Prepared:
    """The models, the period map compiled to C (once per machine) and the preconditioner,
    at the case's power-flow point, built anew at each call; a droop island's carriers read
    where its units' angles put them at ``lock_at`` (the power flow's by default). Raises
    CaseError for a map above ``caps``, before it is built."""
    base = _base(case, caps)
    return _map(case, base, base.x_pf if lock_at is None else lock_at[: base.model.n_x], base.build_s)


def relocked(prep: Prepared, x: FloatArray) -> Prepared:
    """``prep``'s map built anew with a droop island's carriers where x puts them (the
    base and the size checked kept); ``prep`` itself unchanged."""
    return _map(prep.case, prep.base, x[: prep.model.n_x], 0.0)


def _map(case: Case, base: _Base, lock_x: FloatArray, base_build_s: float) -> Prepared:
    """The period map on ``base`` with the carriers locked as at ``lock_x``, compiled, and
    the shooting problem on it."""
    bridges, ode, model = base.bridges, base.ode, base.model
    start = time.perf_counter()
    p = model.p_nominal
    sampling = locked_sampling(bridges, ode, lock_x, p) if bridges.interleaved or ode.lock is not None else None
    functions = build_period_functions(bridges, ode, base.max_step_s, sampling)
    built = time.perf_counter()
    # The record runs once a solve, in CasADi's virtual machine: 0.35 s against 0.07 s
    # compiled on pss_9dg, where its 0.5 MB of C would add 4.7 s of compiler to the first run.
    # Newton's products Phi v take the block tangent's first lane (the same arithmetic, the
    # lanes being the one-direction step's): the one-direction tangent's 17 CPU-s of compile
    # on pss_9dg went to save 30 % of a product 5 times a solve.
    compiled, libraries = compiled_announced([functions.period, functions.block_tangent], bodies=functions.bodies)
    compiled_at = time.perf_counter()
    held = _held_names(model, bridges, sampling)
    x_pf, (x_flat, _) = base.x_pf, flat_point(base.synchronous)
    if held:
        assert sampling is not None
        omega = base.net.omega_nom_rad_s
        x_pf, x_flat = (np.concatenate([x, _held_at(ode, bridges, sampling, x, p, omega)]) for x in (x_pf, x_flat))
    return Prepared(
        case,
        base,
        model,
        bridges,
        ode,
        functions,
        compiled,
        _problem(base, compiled, sampling, len(held), functions.tangent),
        sampling,
        x_pf,
        x_flat,
        (*model.state_names, *held),
        {"build": base_build_s + built - start, "compile": compiled_at - built},
        {name: Library(name, path) for name, path in libraries.items()},
    )


def _problem(
    base: _Base, compiled: dict[str, Any], sampling: Sampling | None, n_held: int, tangent: Any
) -> ShootingProblem:
    """Newton shooting on the compiled map, preconditioned by the averaged monodromy.
    Newton's products Phi v take the block tangent's first lane where it is compiled (its
    lanes are vector code: a lane costs about one direction); CasADi's VM evaluates every
    lane, and there they take ``tangent``, the one-direction function, whose operations are
    the first lane's (the same bits) at a quarter of the block's time on droop_3dg."""
    model, p = base.model, base.model.p_nominal
    blocks = _Blocks(compiled["block_tangent"], p, min(os.cpu_count() or 1, MAX_WORKERS))
    return ShootingProblem(
        period=lambda x: np.asarray(compiled["period"](x, p), dtype=float).ravel(),
        tangent=_one_direction(tangent, p) if compiler_flags() == (VM,) else blocks.one,
        block_tangent=blocks,
        reduction=_with_held(base.reduction, n_held),
        angle_states=model.stationary.angle_states if model.stationary is not None else np.zeros(0, dtype=np.int64),
        # a held sample is replaced within a period: it has no dynamics of its own to precondition
        preconditioner=scipy.linalg.block_diag(base.monodromy, np.zeros((n_held, n_held))),
        parallel_columns=BLOCK * blocks.workers,
        within=_lock_holds(base.ode, sampling, base.bridges.carrier_s, p),
    )


def _one_direction(tangent: Any, p: FloatArray) -> Tangent:
    """(P(x), Phi v) by the one-direction tangent, evaluated as it is (CasADi's VM)."""

    def product(x: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        x_t, image = tangent(x, p, v)
        return np.asarray(x_t, dtype=float).ravel(), np.asarray(image, dtype=float).ravel()

    return product


def _base(case: Case, caps: MapCaps) -> _Base:
    start = time.perf_counter()
    net = compile_network(case)
    bridges = read_bridges(case, net)
    synchronous = build_model(case, net)
    model = build_model(case, net, stationary=True)
    x_pf, z_pf = power_flow_point(synchronous, accurate_power_flow(case))
    ode = ode_of(model, bridges, x_pf)
    check_modulation(case, bridges, np.asarray(ode.reference(0.0, x_pf, model.p_nominal), dtype=float).ravel())
    red = reduction(model)
    a = reduced_state_matrix(state_matrix(synchronous, x_pf, z_pf, synchronous.p_nominal), red)
    fastest = float(np.max(np.abs(np.linalg.eigvals(a)))) + net.omega_nom_rad_s
    # h |lambda| <= 1/4 on the fastest mode: stable for RK4 with room, and accurate enough
    # that four times the steps move the orbit by less than 1e-6 p.u. (tested).
    max_step_s = STEP_TIMES_FASTEST_RATE / fastest
    check_map_size(case, model, bridges, max_step_s, caps)  # before the monodromy over its period
    monodromy = scipy.linalg.expm(a * _period_s(model, bridges, ode, x_pf))
    return _Base(net, bridges, synchronous, model, ode, x_pf, red, monodromy, max_step_s, time.perf_counter() - start)


def check_map_size(case: Case, model: Model, bridges: Bridges, max_step_s: float, caps: MapCaps) -> None:
    """Refuse a period map above ``caps`` (CaseError naming the key that made it)."""
    steps = carrier_steps(bridges, max_step_s)
    units = [dg for dg in case.dgs if dg.get("converter") is not None]
    if steps == bridges.steps_per_carrier:
        made_by = f"converter.steps_per_carrier {steps}"
        most = next((dg for dg in units if dg["converter"]["steps_per_carrier"] == steps), None)
        where = {"table": "dgs", "row": str(most["id"]), "key": "converter.steps_per_carrier"} if most else {}
    else:
        made_by = (
            f"a carrier period of {bridges.carrier_s:.3g} s in steps of at most {max_step_s:.3g} s (a quarter over "
            "the averaged model's fastest rate: a very small filter or line L or C, or a low base.f_hz, makes it)"
        )
        where = {}
    if bridges.any_switched:
        PSS_CARRIER_STEPS.check(
            steps,
            made_by,
            "fewer steps_per_carrier, a larger filter, or a higher carrier",
            caps.carrier_steps,
            file=case.source,
            **where,
        )
    if units:  # one carrier for all (read_bridges), given as m_f or as f_carrier_hz
        conv = units[0]["converter"]
        carrier = {"table": "dgs", "row": str(units[0]["id"]), "key": "converter.m_f"}
        if conv.get("m_f") is None:
            carrier["key"] = "converter.f_carrier_hz"
    else:
        carrier = {"table": "base", "key": "f_hz"}
    PSS_STATE_STEPS.check(
        float(steps) * bridges.m_f * model.n_x,
        f"m_f {bridges.m_f} carriers x {steps} steps ({made_by}) x {model.n_x} states",
        "a lower carrier (m_f, f_carrier_hz) or fewer steps_per_carrier",
        caps.state_steps,
        file=case.source,
        **carrier,
    )


def pss(
    case: Case | Prepared,
    init: str = defaults.PSS_INIT,
    tol: float = DEFAULT_TOL_PU,
    max_iter: int = defaults.PSS_MAX_ITER,
    floquet_count: int = defaults.FLOQUET_COUNT,
    method: str = defaults.PSS_METHOD,
    workers: int | None = None,
    scheduler: str | None = None,
    max_cycles: int = DEFAULT_MAX_CYCLES,
    caps: MapCaps = DEFAULT_CAPS,
    on_cycle: Callable[[int, int], None] | None = None,
) -> PssResult:
    """The periodic steady state: Newton shooting to ``tol`` (p.u., infinity norm) from
    ``init`` (pf, flat or cycles:N) by ``method`` (``methods.METHODS``), its Floquet
    multipliers (the ``floquet_count`` largest for newton-krylov, every one where the
    method forms Phi, none for fd and bf), and the orbit's waveforms and harmonics. On a
    ``Prepared`` (``prepare``) it solves on that map, left as it is; on a case it prepares
    its own. The methods' independent tasks run on ``workers`` local processes or on the
    Dask ``scheduler`` given, else in this process. Raises ConvergenceError (with the
    mismatch history and the worst state) if the method does not reach tol. ``max_cycles``
    bounds bf's periods and cycles:N, ``caps`` the period map prepared (a ``Prepared`` was
    checked against its own); CaseError above either, before any build. ``on_cycle(done, at
    most)`` follows the periods of cycles:N, then brute force's."""
    chosen = _method(method)
    cycles = start_cycles(init, max_cycles)  # checked before the minutes a build may take
    tasks = executor(workers, scheduler, min(os.cpu_count() or 1, MAX_WORKERS))
    try:
        prep = case if isinstance(case, Prepared) else prepare(case, caps=caps)
        return _pss(prep, init, cycles, tol, max_iter, floquet_count, chosen, tasks, max_cycles, on_cycle)
    finally:
        tasks.close()


def _method(name: str) -> Method:
    if name not in METHODS:
        raise CaseError(
            f"--method must be one of {', '.join(METHODS)} (or all, as --compare-methods: mgflow.compare_methods), "
            f"got {name!r}"
        )
    return METHODS[name]


@dataclass(frozen=True)
class _Run:
    """How a solve runs: its method, executor, brute force's cap and the cycles' progress."""

    method: Method
    tasks: Executor
    max_cycles: int
    on_cycle: Callable[[int, int], None] | None

    def machinery(self, prep: Prepared) -> tuple[Machinery, float]:
        return machinery(prep, self.method, self.tasks, self.max_cycles, self.on_cycle)


def _pss(
    prep: Prepared,
    init: str,
    cycles: int | None,
    tol: float,
    max_iter: int,
    floquet_count: int,
    method: Method,
    tasks: Executor,
    max_cycles: int,
    on_cycle: Callable[[int, int], None] | None,
) -> PssResult:
    run = _Run(method, tasks, max_cycles, on_cycle)
    timings = dict(prep.timings_s)
    start = time.perf_counter()
    prep, x0, rebuilt_s = _start(prep, cycles, on_cycle)
    timings["init"] = time.perf_counter() - start - rebuilt_s
    timings["compile"] += rebuilt_s
    mach, compile_s = run.machinery(prep)
    timings["compile"] += compile_s
    start = time.perf_counter()
    prep, mach, report, rebuilt_s = _solve(run, prep, mach, x0, tol, max_iter)
    timings["solve"] = time.perf_counter() - start - rebuilt_s
    timings["compile"] += rebuilt_s
    if not report.converged:
        raise _failure(report, prep, tol, max_iter)
    start = time.perf_counter()
    spectrum = method.spectrum(mach, report, floquet_count)
    timings["floquet"] = time.perf_counter() - start
    start = time.perf_counter()
    orbit = _orbit(prep, report.x0)
    tables = orbit_tables(prep.model, prep.bridges, orbit)
    timings["waveforms"] = time.perf_counter() - start
    return PssResult(
        case_name=prep.case.name,
        init=init,
        converged=True,
        mismatch_history=tuple(report.mismatch_history),
        krylov_iterations=tuple(report.krylov_iterations),
        products=report.products + spectrum.products,
        period_s=orbit.period_s,
        m_f=prep.bridges.m_f,
        n_states=len(prep.state_names),
        steps_per_period=prep.functions.steps_per_period,
        x0=report.x0,
        state_names=prep.state_names,
        multipliers=spectrum.multipliers,
        floquet_residual=spectrum.residual,
        orbit=orbit,
        waveforms=waveform_columns(prep.model, orbit),
        harmonics=tables.harmonics,
        units=tables.units,
        timings_s=timings,
        method=method.name,
        cycles=report.cycles,
        mismatch_times_s=tuple(report.times_s),
        phi_mismatch_pu=spectrum.phi_mismatch_pu,
        switched=prep.bridges.any_switched,
    )


def _solve(
    run: _Run, prep: Prepared, mach: Machinery, x0: FloatArray, tol: float, max_iter: int
) -> tuple[Prepared, Machinery, NewtonReport, float]:
    """The method's solve from x0; where an iterate takes a droop unit's carrier past what
    the map follows, the map built anew there and the solve gone on from it (at most
    MAX_LOCK_REBUILDS times). Returns the map and machinery it ended on, the joined report
    and the seconds the rebuilds took."""
    report = run.method.solve(mach, x0, tol, max_iter)
    rebuilt_s = 0.0
    for _ in range(MAX_LOCK_REBUILDS):
        if not report.outside:
            break
        prep, rebuilt_s = _following(prep, report.x0, rebuilt_s)
        mach, compile_s = run.machinery(prep)
        rebuilt_s += compile_s
        more = run.method.solve(mach, report.x0, tol, max_iter - len(report.mismatch_history))
        report = _joined(report, more)
    return prep, mach, report, rebuilt_s


def _joined(report: NewtonReport, more: NewtonReport) -> NewtonReport:
    """``more`` after ``report``: the histories, counts and times run on."""
    elapsed = report.times_s[-1] if report.times_s else 0.0
    return dataclasses.replace(
        more,
        mismatch_history=report.mismatch_history + more.mismatch_history,
        krylov_iterations=report.krylov_iterations + more.krylov_iterations,
        products=report.products + more.products,
        times_s=report.times_s + [elapsed + t for t in more.times_s],
        cycles=report.cycles + more.cycles,
    )


def _failure(report: NewtonReport, prep: Prepared, tol: float, max_iter: int) -> ConvergenceError:
    magnitude = np.abs(report.residual)
    finite = bool(np.all(np.isfinite(magnitude)))
    worst = int(np.argmax(np.where(np.isfinite(magnitude), magnitude, np.inf)))
    if report.note:
        why = report.note
    elif finite:
        why = f"Newton shooting did not reach {tol:g} p.u. in {max_iter} iterations"
    else:
        why = (
            f"the state grows without bound within one period from iterate {len(report.mismatch_history) - 1} "
            "(an orbit this unstable cannot be shot; a current loop sampled once a carrier with kpc above "
            "L f_carrier does this)"
        )
    return ConvergenceError(
        why,
        iterations=len(report.mismatch_history) - 1,
        mismatch_history=report.mismatch_history,
        worst_equation=f"periodicity of {prep.state_names[worst]}",
        worst_mismatch=float(abs(report.residual[worst])),
        elapsed_s=report.times_s[-1] if report.times_s else 0.0,
        times_s=list(report.times_s),
    )


def machinery(
    prep: Prepared,
    method: Method,
    tasks: Executor,
    max_cycles: int,
    on_cycle: Callable[[int, int], None] | None = None,
) -> tuple[Machinery, float]:
    """The period map as ``method`` uses it, with the functions it needs compiled (and the
    compile time that took) and what its set-up reads of the case (``Method.setup``).
    ``on_cycle(done, at most)`` follows brute force's periods."""
    start = time.perf_counter()
    for role in method.needs:
        library(prep, role)
    mach = Machinery(
        prep.problem,
        prep.model.p_nominal,
        prep.bridges.carrier_s,
        prep.bridges.m_f,
        tasks,
        lambda role: library(prep, role),
        max_cycles,
        on_cycle=on_cycle,
        x_pf=prep.x_pf,
        switched=prep.bridges.any_switched,
    )
    compile_s = time.perf_counter() - start
    return method.setup(mach), compile_s


def library(prep: Prepared, role: str) -> Library:
    """The compiled function of ``role`` (period, block_tangent, carrier, carrier_exact,
    carrier_dee, half_period), compiled the first time a method needs it."""
    if role not in prep.libraries:
        function = _role_function(prep, role)
        _, paths = compiled_announced([function], f"the period map's {role} function", prep.functions.bodies)
        prep.libraries[role] = Library(function.name(), paths[function.name()])
    return prep.libraries[role]


def compiled_announced(
    functions: list[Any], what: str = "the period map", bodies: Mapping[str, str] | None = None
) -> tuple[dict[str, Any], dict[str, Path]]:
    """``compile_functions``, said on stderr: "compiling <what> (once per case, cached in
    DIR)" before the compiler runs (a spinner and the seconds on a terminal), else that the
    cache held it; a user otherwise sees minutes of silence on a case's first run."""
    directory = cache_dir()
    progress = Progress(f"compiling {what} (once per case, cached in {directory})")
    try:
        compiled, paths, ran = compile_functions(functions, on_compile=progress.start, bodies=bodies)
    finally:
        progress.stop()
    if not ran:
        notice(f"{what}: compiled on an earlier run, loaded from the cache in {directory}")
    return compiled, paths


def _role_function(prep: Prepared, role: str) -> Any:
    functions = prep.functions
    if role == "carrier":
        return functions.carrier
    if role in ("carrier_exact", "carrier_dee"):
        return functions.carrier_tangent(role.removeprefix("carrier_"))
    if role == "half_period":
        return half_period(functions, prep.bridges)
    raise ValueError(f"no compiled function for {role!r}")


class _Blocks:
    """Phi V for any number of columns: BLOCK columns a call, ``workers`` calls at once on
    threads (CasADi's thread map of the compiled function), the last call padded with zeros."""

    def __init__(self, function: Any, p: FloatArray, workers: int) -> None:
        self.p = p
        self.single = function
        self.workers = max(1, workers)
        self.parallel = function.map(self.workers, "thread", self.workers) if self.workers > 1 else None

    def one(self, x: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(P(x), Phi v) for one direction v, the first column of one call."""
        padded = np.zeros((len(v), BLOCK))
        padded[:, 0] = v
        x_t, images = self.single(x, self.p, padded)
        return np.asarray(x_t, dtype=float).ravel(), np.asarray(images, dtype=float)[:, 0]

    def __call__(self, x: FloatArray, v: FloatArray) -> FloatArray:
        blocks = math.ceil(v.shape[1] / BLOCK)
        calls = 1 if blocks <= 1 or self.parallel is None else self.workers
        width = calls * BLOCK
        out = []
        for first in range(0, v.shape[1], width):
            chunk = v[:, first : first + width]
            padded = np.hstack([chunk, np.zeros((v.shape[0], width - chunk.shape[1]))])
            if calls == 1 or self.parallel is None:
                images = self.single(x, self.p, padded)[1]
            else:
                images = self.parallel(np.tile(x[:, None], calls), np.tile(self.p[:, None], calls), padded)[1]
            out.append(np.asarray(images, dtype=float)[:, : chunk.shape[1]])
        return np.hstack(out)


def start_cycles(init: str, max_cycles: int = DEFAULT_MAX_CYCLES) -> int | None:
    """The periods to integrate from the flat start (0: flat itself), None for the power
    flow; N of cycles:N in ASCII digits (str.isdigit and int also take '²' and other
    scripts' digits), at most ``max_cycles``."""
    if init == "pf":
        return None
    if init == "flat":
        return 0
    match = re.fullmatch(r"cycles:([0-9]+)", init)
    digits = match[1].lstrip("0") if match is not None else ""
    if not digits:
        raise CaseError(f"--init must be pf, flat or cycles:N with N a positive integer, got {init!r}")
    # counted as a float first: int() refuses 4300 digits, which are far above any cap
    PSS_CYCLES.check(float(digits), f"--init {init}", "fewer cycles (or --init pf: the power flow's start)", max_cycles)
    return int(digits)


def _start(
    prep: Prepared, cycles: int | None, on_cycle: Callable[[int, int], None] | None = None
) -> tuple[Prepared, FloatArray, float]:
    """The start, the map built for it (a droop island's carriers where it has them) and the
    compile time that took."""
    x = prep.x_pf.copy() if cycles is None else prep.x_flat.copy()
    compile_s = 0.0
    for done in range(1, (cycles or 0) + 1):
        prep, compile_s = _following(prep, x, compile_s)
        x = prep.problem.period(x)
        x[prep.problem.angle_states] -= 2.0 * math.pi
        if on_cycle is not None:
            on_cycle(done, cycles or 0)
    prep, compile_s = _following(prep, x, compile_s)
    return prep, x, compile_s


def _following(prep: Prepared, x: FloatArray, compile_s: float) -> tuple[Prepared, float]:
    """The map, built anew where x has taken a droop unit's carrier past what it follows."""
    if prep.problem.within(x):
        return prep, compile_s
    prep = relocked(prep, x)
    return prep, compile_s + prep.timings_s["compile"]


def _lock_holds(ode: Ode, sampling: Sampling | None, carrier_s: float, p: FloatArray) -> Callable[[FloatArray], bool]:
    """Whether the map follows a droop island's carriers at x (``lock_drift_s``)."""
    if sampling is None or not any(sampling.locked):
        return lambda x: True
    margin_s = MARGIN * carrier_s
    n_x = ode.n_x
    return lambda x: lock_drift_s(sampling, ode, x[:n_x], p) <= margin_s


def _orbit(prep: Prepared, x0: FloatArray) -> Orbit:
    """One period from x0, each step's end recorded (its outputs and its bridge voltages)."""
    p = prep.model.p_nominal
    ts, us, ys = (np.asarray(out, dtype=float) for out in prep.functions.record(x0, p))
    start = np.asarray(prep.ode.outputs(0.0, x0[: prep.ode.n_x], p), dtype=float)
    outputs = np.hstack([start, ys])
    t_s = np.concatenate([[0.0], ts.ravel()])
    clock = _clock_unit(prep.model)
    if clock is not None:
        # The map's time is the clock unit's angle over omega*: the real time is the integral of 1 / nu.
        rate = 1.0 / outputs[prep.model.output_index[f"{clock}.nu"]]
        t_s = np.concatenate([[0.0], np.cumsum(np.diff(t_s) * (rate[1:] + rate[:-1]) / 2.0)])
    return Orbit(t_s=t_s, outputs=outputs, bridge=us, period_s=float(t_s[-1]))


def _period_s(model: Model, bridges: Bridges, ode: Ode, x: FloatArray) -> float:
    """The period at x: the clock's (in a droop island, one turn of its first unit at the
    frequency it has at x)."""
    clock = _clock_unit(model)
    if clock is None:
        return bridges.period_s
    outputs = np.asarray(ode.outputs(0.0, x, model.p_nominal), dtype=float).ravel()
    return bridges.period_s / float(outputs[model.output_index[f"{clock}.nu"]])


def _clock_unit(model: Model) -> str | None:
    """The unit whose angle is the map's time (a droop-only island), else None."""
    return model.stationary.clock_unit if model.stationary is not None else None


def _held_names(model: Model, bridges: Bridges, sampling: Sampling | None) -> list[str]:
    """The samples the switched units hold, states of the map when the carriers are
    interleaved or locked."""
    if sampling is None:
        return []
    units = [unit for unit, s in zip(model.net.units.ids, bridges.switched, strict=True) if s]
    return [f"{unit}.held_{part}" for unit in units for part in ("alpha", "beta")]


def _held_at(
    ode: Ode, bridges: Bridges, sampling: Sampling, x: FloatArray, p: FloatArray, omega_rad_s: float
) -> FloatArray:
    """The samples held at t = 0 on the steady rotation through x: each unit's reference
    turned back to its last sampling instant, a carrier period before where x puts it."""
    reference = np.asarray(ode.reference(0.0, x, p), dtype=float).ravel()
    held = []
    for i, instant in enumerate(sampling.nominal_s):
        turned = complex(reference[2 * i], reference[2 * i + 1]) * np.exp(
            1j * omega_rad_s * (instant - bridges.carrier_s)
        )
        held += [turned.real, turned.imag]
    return np.array(held)


def _with_held(red: Reduction, count: int) -> Reduction:
    """The reduction with ``count`` held samples appended, all kept."""
    if not count:
        return red
    n = red.basis.shape[0]
    kept = np.concatenate([red.kept, n + np.arange(count)])
    return Reduction(kept, scipy.sparse.csc_matrix(scipy.sparse.block_diag([red.basis, scipy.sparse.identity(count)])))
