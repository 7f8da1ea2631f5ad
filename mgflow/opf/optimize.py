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
from mgflow.results import KeyedTable, ResultMethods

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
        }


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
    v_set into the case, solve the Newton power flow, and compare the operating point,
    the capacity and box constraints and the objective."""
    problems: list[str] = []
    settings = [(d["id"], key, d[key]) for d in reported["dgs"] for key in ("kp", "kq", "v_set_pu")]
    try:
        pf = solve(case.with_values(settings))
    except ConvergenceError as error:
        return {"passed": False, "problems": [f"the Newton power flow with these settings fails: {error}"]}
    s_kva = float(case.base["s_kva"])
    dv = max(abs(pf.buses[b["id"]]["v_pu"] - b["v_pu"]) for b in reported["buses"])
    da = max(abs(math.radians(pf.buses[b["id"]]["angle_deg"] - b["angle_deg"])) for b in reported["buses"])
    df = abs(pf.frequency_hz - reported["frequency_hz"]) / float(case.base["f_hz"])
    dpq = max(
        max(abs(pf.dgs[d["id"]]["p_kw"] - d["p_kw"]), abs(pf.dgs[d["id"]]["q_kvar"] - d["q_kvar"])) / s_kva
        for d in reported["dgs"]
    )
    for label, value in (("|V|", dv), ("angle", da), ("frequency", df), ("unit P, Q", dpq)):
        if value > tol_pu:
            problems.append(f"{label} differs from the Newton solution by {value:.2e} p.u.")
    capacity_excess = 0.0
    for d in reported["dgs"]:
        if d.get("s_max_kva") is not None:
            excess = (pf.dgs[d["id"]]["s_kva"] - d["s_max_kva"]) / s_kva
            capacity_excess = max(capacity_excess, excess)
            if excess > tol_pu:
                problems.append(f"unit {d['id']} exceeds its capacity by {excess:.2e} p.u.")
    for key in ("kp", "kq", "v_set_pu"):
        lo, hi = decision_box(case, key, np.array([dg[key] for dg in case.dgs], dtype=float))
        for k, d in enumerate(reported["dgs"]):
            if not lo[k] * (1 - 1e-9) <= d[key] <= hi[k] * (1 + 1e-9):
                problems.append(f"unit {d['id']}: {key} {d[key]:g} outside [{lo[k]:g}, {hi[k]:g}]")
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
        "max_error": {"v_pu": dv, "angle_deg": math.degrees(da), "frequency_pu": df, "pq_pu": dpq},
        "capacity_excess_pu": capacity_excess,
        "objective_recomputed": objective,
    }
    margin = (case.opf or {}).get("min_damping_per_s")
    if margin is not None:
        from mgflow.dynamics.builder import build_model
        from mgflow.dynamics.modes import operating_point_modes

        sigma = operating_point_modes(build_model(case.with_values(settings))).max_real_part
        report["max_real_part"] = sigma
        if sigma > -float(margin) * (1.0 - 1e-6):
            problems.append(f"the rightmost mode has a real part of {sigma:.4g} 1/s, above -{margin:g}")
        report["passed"] = not problems
    return report
