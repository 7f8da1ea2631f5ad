"""Solve the EOPF, report it, and re-check every optimum with the Newton power flow."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from mgflow import devices, elements
from mgflow.case.model import Case
from mgflow.errors import ConvergenceError
from mgflow.network import FloatArray, Network, compile_network
from mgflow.opf.model import NO_LIMIT_PU, OpfProblem, build, decision_box
from mgflow.pf.result import PowerFlowResult
from mgflow.pf.solve import solve
from mgflow.results import FileContent, KeyedTable, ResultMethods, table_files

# IPOPT's statuses that mean the problem has no solution, as opposed to a solver failure.
_INFEASIBLE = {"Infeasible_Problem_Detected", "Local_Infeasibility"}
CHECK_TOL_PU = 1e-6
BOUND_SHARE = 0.02  # a decision this close to a bound (relative) is reported as on it


@dataclass(frozen=True)
class OpfResult(ResultMethods):
    """One EOPF solve; ``to_dict`` is the JSON of ``mgflow opf --json``. ``dgs`` and
    ``buses`` are tables keyed by id (``result.dgs["DG1"]["kp"]``)."""

    status: str  # optimal | infeasible | failed
    message: str
    objective: float
    f_eta: float
    f_v: float
    frequency_hz: float
    dgs: KeyedTable
    buses: KeyedTable
    solver: Mapping[str, Any]
    check: Mapping[str, Any] = field(default_factory=dict)
    stability: Mapping[str, Any] | None = None  # the rightmost mode at the optimum, where checked
    warnings: list[str] = field(default_factory=list)
    timings_s: Mapping[str, float] = field(default_factory=dict)
    warm: Mapping[str, FloatArray] = field(default_factory=dict, repr=False, compare=False)
    # the case's own droop settings at the same loads (mgflow opf's comparison), where run
    baseline: Mapping[str, Any] | None = None

    @property
    def optimal(self) -> bool:
        return self.status == "optimal"

    def tables(self) -> Mapping[str, KeyedTable]:
        return {"dgs": self.dgs, "buses": self.buses}

    def dg(self, dg_id: str) -> dict[str, Any]:
        """``dgs[dg_id]``."""
        row: dict[str, Any] = self.dgs[dg_id]
        return row

    def settings(self) -> list[tuple[str, str, float]]:
        """The chosen (unit, key, value) triples, ready for ``Case.with_values``."""
        return [(d["id"], key, d[key]) for d in self.dgs for key in ("kp", "kq", "v_set_pu")]

    def warned(self, *notes: str) -> OpfResult:
        return replace(self, warnings=[*self.warnings, *notes])

    def to_dict(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "message": self.message,
            "objective": self.objective,
            "f_eta": self.f_eta,
            "f_v": self.f_v,
            "frequency_hz": self.frequency_hz,
            "dgs": self.dgs.records(),
            "buses": self.buses.records(),
            "solver": dict(self.solver),
            "check": dict(self.check),
            "stability": None if self.stability is None else dict(self.stability),
            "warnings": list(self.warnings),
            "timings_s": dict(self.timings_s),
            **({} if self.baseline is None else {"baseline": dict(self.baseline)}),
        }

    def files(self) -> Mapping[str, FileContent]:
        """result.json (what ``mgflow check`` reads back), dgs.csv and buses.csv."""
        return table_files(self.to_dict(), ("dgs", "buses"), "result.json")


def objective_terms(case: Case, pf: PowerFlowResult) -> tuple[float, float, dict[str, float | None], dict[str, float]]:
    """(F_eta in kW^2, F_V, efficiency and P_in of each unit) of a power-flow solution,
    P_in from eq. 3.4: the objective of eq. 3.8 evaluated without the NLP."""
    opf = case.opf_settings
    f_v = sum((pf.buses[b]["v_pu"] - float(opf["v_ref_pu"])) ** 2 for b in opf["pcc"])
    f_eta = 0.0
    eta: dict[str, float | None] = {}
    p_in: dict[str, float] = {}
    for dg in case.dgs:
        curve = dg.get("efficiency")
        p_out = pf.dgs[dg["id"]]["p_kw"]
        if not curve:
            eta[dg["id"]] = None
            continue
        value = float(devices.efficiency_from_output(p_out, curve["a1"], curve["a0"], curve["b1"], curve["b0"]))
        eta[dg["id"]] = value
        p_in[dg["id"]] = p_out / value if value > 0 else math.nan
        f_eta += (p_in[dg["id"]] - p_out) ** 2
    return f_eta, f_v, eta, p_in


def _initial_guess(problem: OpfProblem, case: Case) -> FloatArray:
    """The Newton solution with the case's own droop settings, or a flat start."""
    sl, lay, net = problem.slices, problem.layout, problem.net
    x0 = np.zeros(problem.lbx.shape)
    x0[sl["vm"]] = 1.0
    x0[sl["kp"]] = net.units.kp_rad_s_w / problem.kp_ref
    x0[sl["kq"]] = net.units.kq_v_var / problem.kq_ref
    x0[sl["v_set"]] = net.units.v_set_pu
    try:
        pf = solve(case)
    except ConvergenceError:
        x0[sl["p_in"]] = 1.0
        return np.clip(x0, problem.lbx, problem.ubx)
    state = pf.single_state()
    x0[sl["theta"]] = state.theta_rad[lay.theta]
    x0[sl["vm"]] = state.vm_pu[lay.vm]
    if lay.has_dw:
        x0[sl["dw"]] = (state.nu - 1.0) * net.omega_nom_rad_s
    _, _, _, p_in = objective_terms(case, pf)
    x0[sl["p_in"]] = [p_in.get(net.units.ids[k], 1.0) for k in problem.eff_units]
    return np.clip(np.nan_to_num(x0, nan=1.0), problem.lbx, problem.ubx)


def optimize(
    case: Case,
    *,
    problem: OpfProblem | None = None,
    warm: Mapping[str, FloatArray] | None = None,
    check: bool = True,
    stability_check: bool = True,
    stability: Any = None,
) -> OpfResult:
    """The EOPF of ``case``. ``problem`` reuses an NLP built for this case's network (its
    loads and capacities may differ: they are parameters); ``warm`` is the ``warm`` of an
    earlier result, to start from. Infeasibility and failure come back as a status, never
    as an exception: a profile goes on past them. With ``opf.min_damping_per_s`` the
    optimum is made small-signal stable with that margin (``mgflow.opf.stability``);
    without it, ``stability_check`` computes the rightmost mode of the optimum where the
    units have filters, and warns when it is unstable; ``stability`` (a
    ``mgflow.opf.stability.StabilityCheck`` of this case's family) reuses a model built
    once."""
    start = time.perf_counter()
    problem = problem if problem is not None else build(case)
    build_s = time.perf_counter() - start
    margin = (case.opf or {}).get("min_damping_per_s")
    result = solve_once(case, problem, warm)
    result = replace(result, solver={**result.solver, "build_s": build_s})
    if margin is not None and result.optimal:
        from mgflow.opf.stability import enforce_damping

        def with_cuts(cuts: FloatArray, start: Mapping[str, FloatArray]) -> OpfResult:
            return solve_once(case, problem, start, cuts)

        def pinned(decisions: FloatArray) -> OpfResult:
            return solve_once(case, problem, None, decisions=decisions)

        result = enforce_damping(case, problem, result, float(margin), with_cuts, pinned)
    elif stability_check and result.optimal:
        from mgflow.opf.stability import StabilityCheck

        checker = stability if stability is not None else StabilityCheck(case)
        result = _with_stability(result, checker.at(case, result.settings()))
    if result.optimal:
        result = result.warned(*_advice(case, problem, result))
    if check and result.optimal:
        report = check_result(result.to_dict(), case)
        result = replace(result, check=report)
        if not report["passed"]:
            result = replace(
                result,
                status="failed",
                message=f"the optimum does not survive the Newton re-check: {report['problems']}",
            )
    return replace(result, timings_s={"total": time.perf_counter() - start, **result.timings_s})


def _with_stability(result: OpfResult, stability: Mapping[str, Any] | None) -> OpfResult:
    result = replace(result, stability=stability)
    if stability is not None and not stability["checked"]:
        return result.warned(f"small-signal stability {stability['message']}")
    if stability is not None and not stability["stable"]:
        judged = "UNSTABLE" if stability["status"] == "unstable" else "marginal (mgflow.dynamics.stability)"
        return result.warned(
            f"the optimum is small-signal {judged}: rightmost mode {stability['max_real_part']:.4g} 1/s "
            "(mgflow modes on the optimal case shows it); set opf.min_damping_per_s to require a margin"
        )
    return result


def _advice(case: Case, problem: OpfProblem, result: OpfResult) -> list[str]:
    """What a user should know of an optimum: decisions held by their bounds, and an
    objective with nothing but voltages in it."""
    notes = []
    if not any(dg.get("efficiency") for dg in case.dgs):
        notes.append("no unit has an efficiency curve: the objective is the PCC voltage term alone")
    on_bounds = []
    for key in ("kp", "kq", "v_set_pu"):
        low, high = decision_box(case, key, np.array([dg[key] for dg in case.dgs], dtype=float))
        for k, dg in enumerate(result.dgs):
            # IPOPT stays a little inside a bound that the objective hardly feels
            if abs(dg[key] - high[k]) <= BOUND_SHARE * abs(high[k]):
                on_bounds.append(f"{dg['id']}.{key} at its upper bound {high[k]:g}")
            elif abs(dg[key] - low[k]) <= BOUND_SHARE * abs(low[k]):
                on_bounds.append(f"{dg['id']}.{key} at its lower bound {low[k]:g}")
    if on_bounds:
        notes.append(
            f"decisions at (within {100 * BOUND_SHARE:g} % of) their bounds, opf.bounds: " + ", ".join(on_bounds)
        )
    return notes


def solve_once(
    case: Case,
    problem: OpfProblem,
    warm: Mapping[str, FloatArray] | None,
    cuts: FloatArray | None = None,
    decisions: FloatArray | None = None,
) -> OpfResult:
    """One IPOPT solve of the NLP with the loads, capacities and stability cuts given;
    ``decisions`` (scaled kp, kq, v_set) pins them: the operating point of those settings
    with every constraint checked."""
    built = time.perf_counter()
    net = compile_network(case) if problem.case is not case else problem.net
    params = problem.parameters(net, cuts)
    lbx, ubx = problem.lbx, problem.ubx
    if decisions is not None:
        lbx, ubx = lbx.copy(), ubx.copy()
        lbx[problem.decision_slice] = ubx[problem.decision_slice] = decisions
    bounds = {"lbx": lbx, "ubx": ubx, "lbg": problem.lbg, "ubg": problem.ubg}
    if warm:
        solver = problem.warm_solver
        raw = solver(x0=warm["x"], lam_x0=warm["lam_x"], lam_g0=warm["lam_g"], p=params, **bounds)
    else:
        solver = problem.solver
        x0 = _initial_guess(problem, case)
        raw = solver(x0=np.clip(x0, lbx, ubx), p=params, **bounds)
    solved = time.perf_counter()
    stats = solver.stats()
    x = np.array(raw["x"]).ravel()
    status_text = str(stats["return_status"])
    success = bool(stats["success"])
    g = np.array(raw["g"]).ravel()
    violation = np.maximum(problem.lbg - g, 0) + np.maximum(g - problem.ubg, 0)
    if success:
        status, message = "optimal", "optimal"
    elif status_text in _INFEASIBLE or violation.max(initial=0.0) > 1e-6:
        status, message = "infeasible", _infeasibility_message(problem, net, violation, status_text)
    else:
        status, message = "failed", f"IPOPT stopped: {status_text}"
    solver_report = {
        "return_status": status_text,
        "iterations": int(stats["iter_count"]),
        "time_s": solved - built,
        "build_s": 0.0,
        "warm_start": bool(warm),
    }
    warm_start = {"x": x, "lam_x": np.array(raw["lam_x"]).ravel(), "lam_g": np.array(raw["lam_g"]).ravel()}
    return _result(problem, net, x, params, status, message, solver_report, warm_start)


def _infeasibility_message(problem: OpfProblem, net: Network, violation: FloatArray, status_text: str) -> str:
    kw = net.s_base_va / 1e3
    s_max = net.units.s_max_pu
    if not np.isnan(s_max).any():
        load = float(net.power_loads.p_pu.sum() * kw)
        il = net.impedance_loads
        load += float(np.sum(elements.series_admittance(il.r_pu, il.x_pu, 1.0)[0]) * kw)  # at 1 p.u.
        capacity = float(s_max.sum() * kw)
        if capacity < load:
            return f"the units' total capacity {capacity:.3f} kVA is below the load {load:.3f} kW (at 1 p.u.)"
    worst = int(np.argmax(violation))
    return f"the {problem.g_labels[worst]} constraint is violated by {violation[worst]:.3e} p.u. (IPOPT: {status_text})"


def _result(
    problem: OpfProblem,
    net: Network,
    x: FloatArray,
    params: FloatArray,
    status: str,
    message: str,
    solver: Mapping[str, Any],
    warm: Mapping[str, FloatArray],
) -> OpfResult:
    vm, theta, nu, p_unit, q_unit, f_eta, f_v = (np.array(v).ravel() for v in problem.outputs(x, params))
    sl = problem.slices
    kw = net.s_base_va / 1e3
    kp = x[sl["kp"]] * problem.kp_ref
    kq = x[sl["kq"]] * problem.kq_ref
    v_set = x[sl["v_set"]]
    p_in = dict(zip(problem.eff_units.tolist(), x[sl["p_in"]].tolist(), strict=True))
    s_max = params[2 * problem.n_pl : 2 * problem.n_pl + len(net.units.ids)]
    dgs = []
    for k, dg_id in enumerate(net.units.ids):
        p_kw = float(p_unit[k] * kw)
        entry: dict[str, Any] = {
            "id": dg_id,
            "kp": float(kp[k]),
            "kq": float(kq[k]),
            "v_set_pu": float(v_set[k]),
            "p_kw": p_kw,
            "q_kvar": float(q_unit[k] * kw),
            "s_kva": float(math.hypot(p_unit[k], q_unit[k]) * kw),
            "s_max_kva": float(s_max[k] * kw) if s_max[k] < NO_LIMIT_PU else None,
            "p_in_kw": p_in.get(k),
            "efficiency": p_kw / p_in[k] if k in p_in and p_in[k] > 0 else None,
        }
        dgs.append(entry)
    alpha, beta = problem.weights
    buses = [
        {"id": node, "v_pu": float(vm[i]), "angle_deg": float(np.degrees(theta[i]))}
        for i, node in enumerate(net.node_ids)
    ]
    return OpfResult(
        status=status,
        message=message,
        objective=float(alpha * f_eta[0] + beta * f_v[0]),
        f_eta=float(f_eta[0]),
        f_v=float(f_v[0]),
        frequency_hz=float(nu[0] * net.case.base["f_hz"]),
        dgs=KeyedTable.from_rows(dgs),
        buses=KeyedTable.from_rows(buses),
        solver=solver,
        timings_s={"solve": float(solver["time_s"])},
        warm=warm,
    )


def check_result(reported: dict[str, Any], case: Case, tol_pu: float = CHECK_TOL_PU) -> dict[str, Any]:
    """Recompute a reported EOPF optimum independently of the NLP: write its kp, kq and
    v_set into the case, solve the Newton power flow, and compare the operating point and
    the objective. Every constraint of the EOPF (the decision box, each unit's capacity,
    the buses' voltage limits, the ``opf.f_hz`` band, the damping margin) is taken from the
    case, never from the result, and checked on both the reported and the recomputed point.
    Differences and limits are in one unit per quantity: |V| p.u., angle deg, frequency Hz,
    P kW, Q kvar, S kVA; each tolerance is ``tol_pu`` on the case's base."""
    settings = [(d["id"], key, d[key]) for d in reported["dgs"] for key in ("kp", "kq", "v_set_pu")]
    problems = _box_problems(reported, case)
    try:
        pf = solve(case.with_values(settings))
    except ConvergenceError as error:
        problems.append(f"the Newton power flow with these settings fails: {error}")
        return {"passed": False, "problems": problems}
    tolerance = check_tolerances(case, tol_pu)
    errors = _differences(reported, pf)
    for label, key in (("|V|", "v_pu"), ("angle", "angle_deg"), ("frequency", "frequency_hz")):
        if errors[key] > tolerance[key]:
            problems.append(f"{label} differs from the Newton solution by {errors[key]:.2e} {_UNIT[key]}")
    for label, key in (("unit P", "p_kw"), ("unit Q", "q_kvar")):
        if errors[key] > tolerance[key]:
            problems.append(f"{label} differs from the Newton solution by {errors[key]:.3e} {_UNIT[key]}")
    capacity_excess_kva = 0.0
    points = _Point.reported(reported), _Point.recomputed(pf)
    for limit in _limits(case):
        worst = max(limit.excess(point) for point in points)
        if limit.quantity == "s_kva":
            capacity_excess_kva = max(capacity_excess_kva, worst)
        if worst > tolerance[limit.quantity]:
            problems.append(limit.describe(*points))
    f_eta, f_v, _, _ = objective_terms(case, pf)
    weights = case.opf_settings["weights"]
    objective = weights["efficiency"] * f_eta + weights["voltage"] * f_v
    d_obj = abs(objective - reported["objective"]) / max(1.0, abs(objective))
    if d_obj > 1e-6:
        problems.append(
            f"the objective recomputed from the power flow is {objective:.9g}, reported {reported['objective']:.9g}"
        )
    report: dict[str, Any] = {
        "passed": not problems,
        "problems": problems,
        "max_error": errors,
        "tolerance": tolerance,
        "capacity_excess_kva": capacity_excess_kva,
        "objective_recomputed": objective,
    }
    margin = (case.opf or {}).get("min_damping_per_s")
    if margin is not None:
        from mgflow.dynamics.builder import build_model
        from mgflow.dynamics.modes import operating_point_modes

        sigma = operating_point_modes(build_model(case.with_values(settings))).max_real_part
        report["max_real_part"] = sigma
        if sigma > -float(margin) * (1.0 - 1e-6):
            problems.append(
                f"opf.min_damping_per_s: the rightmost mode has a real part of {sigma:.4g} 1/s, above -{margin:g}"
            )
        report["passed"] = not problems
    return report


_UNIT = {"v_pu": "p.u.", "angle_deg": "deg", "frequency_hz": "Hz", "p_kw": "kW", "q_kvar": "kvar", "s_kva": "kVA"}


def check_tolerances(case: Case, tol_pu: float = CHECK_TOL_PU) -> dict[str, float]:
    """``tol_pu`` of each checked quantity in its own unit (a p.u. on the case's base)."""
    s_kva = float(case.base["s_kva"])
    return {
        "v_pu": tol_pu,
        "angle_deg": math.degrees(tol_pu),
        "frequency_hz": tol_pu * float(case.base["f_hz"]),
        "p_kw": tol_pu * s_kva,
        "q_kvar": tol_pu * s_kva,
        "s_kva": tol_pu * s_kva,
    }


def _differences(reported: dict[str, Any], pf: PowerFlowResult) -> dict[str, float]:
    """The largest difference of each reported quantity to the Newton solution."""
    buses, dgs = reported["buses"], reported["dgs"]
    return {
        "v_pu": max(abs(pf.buses[b["id"]]["v_pu"] - b["v_pu"]) for b in buses),
        "angle_deg": max(abs(pf.buses[b["id"]]["angle_deg"] - b["angle_deg"]) for b in buses),
        "frequency_hz": abs(pf.frequency_hz - reported["frequency_hz"]),
        "p_kw": max(abs(pf.dgs[d["id"]]["p_kw"] - d["p_kw"]) for d in dgs),
        "q_kvar": max(abs(pf.dgs[d["id"]]["q_kvar"] - d["q_kvar"]) for d in dgs),
    }


def _box_problems(reported: dict[str, Any], case: Case) -> list[str]:
    """The decisions outside the case's ``opf.bounds`` box (or its default box)."""
    chosen = {d["id"]: d for d in reported["dgs"]}
    problems = []
    for key in ("kp", "kq", "v_set_pu"):
        lo, hi = decision_box(case, key, np.array([dg[key] for dg in case.dgs], dtype=float))
        for k, dg in enumerate(case.dgs):
            value = chosen[dg["id"]][key]
            if not lo[k] * (1 - 1e-9) <= value <= hi[k] * (1 + 1e-9):
                problems.append(f"opf.bounds: unit {dg['id']} {key} {value:g} outside [{lo[k]:g}, {hi[k]:g}]")
    return problems


@dataclass(frozen=True)
class _Point:
    """An operating point as the limits read it: |V| of each bus, S of each unit, f."""

    v_pu: dict[str, float]
    s_kva: dict[str, float]
    frequency_hz: float

    @classmethod
    def reported(cls, reported: dict[str, Any]) -> _Point:
        # S from the reported P and Q: the file's own s_kva is not trusted either
        return cls(
            {b["id"]: float(b["v_pu"]) for b in reported["buses"]},
            {d["id"]: math.hypot(d["p_kw"], d["q_kvar"]) for d in reported["dgs"]},
            float(reported["frequency_hz"]),
        )

    @classmethod
    def recomputed(cls, pf: PowerFlowResult) -> _Point:
        return cls(
            {b["id"]: float(b["v_pu"]) for b in pf.buses},
            {d["id"]: math.hypot(d["p_kw"], d["q_kvar"]) for d in pf.dgs},
            float(pf.frequency_hz),
        )

    def value(self, quantity: str, element: str | None) -> float:
        if quantity == "frequency_hz":
            return self.frequency_hz
        values = self.v_pu if quantity == "v_pu" else self.s_kva
        return values[str(element)]


@dataclass(frozen=True)
class _Limit:
    """One inequality of the EOPF as the case states it: ``quantity`` of ``element``
    (a bus's |V|, a unit's S; None: the frequency) within [low, high]."""

    keys: tuple[str, str]  # the case's keys of the lower and the upper bound
    element: str | None
    quantity: str  # v_pu, s_kva or frequency_hz
    low: float
    high: float

    def excess(self, point: _Point) -> float:
        value = point.value(self.quantity, self.element)
        return max(self.low - value, value - self.high, 0.0)

    def describe(self, reported: _Point, recomputed: _Point) -> str:
        unit = _UNIT[self.quantity]
        values = [point.value(self.quantity, self.element) for point in (reported, recomputed)]
        above = max(values) > self.high
        key, bound = (self.keys[1], self.high) if above else (self.keys[0], self.low)
        what = {"v_pu": f"bus {self.element} |V|", "s_kva": f"unit {self.element} S", "frequency_hz": "the frequency"}
        return (
            f"{key}: {what[self.quantity]} {'above' if above else 'below'} {bound:g} {unit}: "
            f"{values[0]:.6g} {unit} reported, {values[1]:.6g} {unit} recomputed"
        )


def _limits(case: Case) -> list[_Limit]:
    """The case's bus voltage limits, unit capacities and frequency band (README: the EOPF)."""
    limits = [
        _Limit(
            ("vmin_pu", "vmax_pu"),
            bus["id"],
            "v_pu",
            float(bus.get("vmin_pu") or -math.inf),
            float(bus.get("vmax_pu") or math.inf),
        )
        for bus in case.buses
        if bus.get("vmin_pu") is not None or bus.get("vmax_pu") is not None
    ]
    limits += [
        _Limit(("s_max_kva", "s_max_kva"), dg["id"], "s_kva", -math.inf, float(dg["s_max_kva"]))
        for dg in case.dgs
        if dg.get("s_max_kva") is not None
    ]
    band = (case.opf or {}).get("f_hz")
    if band is not None:
        limits.append(_Limit(("opf.f_hz", "opf.f_hz"), None, "frequency_hz", float(band[0]), float(band[1])))
    return limits
