"""Load sweeps (thesis eq. 2.48-2.49): P = P0 (1 + lambda) at the load's fixed power factor,
each point warm-started from the previous one, on one compiled network."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mgflow import defaults
from mgflow.case.model import Case
from mgflow.errors import CaseError, ConvergenceError
from mgflow.network import FloatArray, compile_network
from mgflow.pf.formulation import Formulation, State
from mgflow.pf.result import PowerFlowResult
from mgflow.pf.solve import solve


@dataclass(frozen=True)
class SweepPoint:
    lam: float
    result: PowerFlowResult | None  # None when the point did not converge
    message: str = ""

    @property
    def converged(self) -> bool:
        return self.result is not None


class LoadScaling:
    """The formulation of a case with chosen loads scaled by (1 + lambda)."""

    def __init__(self, case: Case, load_ids: Sequence[str] | None) -> None:
        known = [load["id"] for load in case.loads]
        chosen = known if load_ids is None else list(load_ids)
        for load_id in chosen:
            if load_id not in known:
                raise CaseError(
                    f"no load with id {load_id!r} (loads: {', '.join(known)})", case.source, "loads", load_id
                )
        if not chosen:
            raise CaseError("the case has no load to scale", case.source, "loads")
        self.case = case
        self.load_ids = chosen
        self.form = Formulation(compile_network(case))
        net = self.form.net
        self._power = np.isin(np.array(net.power_loads.ids, dtype=object), chosen)
        self._impedance = np.isin(np.array(net.impedance_loads.ids, dtype=object), chosen)

    def set(self, lam: float) -> None:
        self.form.scale_loads(1.0 + lam * self._power.astype(float), 1.0 + lam * self._impedance.astype(float))

    def scaled_case(self, lam: float) -> Case:
        """The case with the chosen loads scaled, as a user would write it."""
        values: list[tuple[str, str, Any]] = []
        for load in self.case.loads:
            if load["id"] not in self.load_ids:
                continue
            if load.get("p_kw") is not None or load.get("q_kvar") is not None:
                values += [(load["id"], k, load[k] * (1 + lam)) for k in ("p_kw", "q_kvar") if load.get(k) is not None]
            else:  # an impedance drawing (1 + lambda) times the power: Z / (1 + lambda)
                values += [(load["id"], k, load[k] / (1 + lam)) for k in ("r_ohm", "l_mh", "x_ohm") if load.get(k)]
        return self.case.with_values(values)


def sweep(
    case: Case,
    lambdas: FloatArray | Sequence[float],
    load_ids: Sequence[str] | None = None,
    *,
    tol: float = defaults.PF_TOL_PU,
    on_point: Callable[[int, SweepPoint], None] | None = None,
) -> list[SweepPoint]:
    """Solve the case at every lambda; a point that fails is recorded and the next one
    starts from the last converged state."""
    scaling = LoadScaling(case, load_ids)
    points = []
    state: State | None = None
    for index, lam in enumerate(lambdas):
        scaling.set(float(lam))
        try:
            result = solve(case, tol=tol, initial=state, formulation=scaling.form)
            state = result.state
            point = SweepPoint(float(lam), result)
        except ConvergenceError as error:
            point = SweepPoint(float(lam), None, str(error))
        points.append(point)
        if on_point:
            on_point(index, point)
    return points


def droop_only(case: Case) -> Case:
    """The same case with every hierarchical unit on plain droop and no secondary control."""
    data = case.to_dict()
    for dg in data.get("dgs") or []:
        dg["control"] = "droop"
    data.pop("secondary", None)
    return case.edited(data)


def point_row(point: SweepPoint) -> dict[str, Any]:
    """The sweep.csv row of a point."""
    row: dict[str, Any] = {"lambda": point.lam, "converged": point.converged}
    result = point.result
    if result is None:
        row["message"] = point.message
        return row
    row |= {"iterations": result.iterations, "frequency_hz": result.frequency_hz}
    for bus in result.buses:
        row[f"{bus['id']}.v_pu"] = bus["v_pu"]
        row[f"{bus['id']}.angle_deg"] = bus["angle_deg"]
    for dg in result.dgs:
        row[f"{dg['id']}.p_kw"] = dg["p_kw"]
        row[f"{dg['id']}.q_kvar"] = dg["q_kvar"]
        row[f"{dg['id']}.loading_pct"] = dg["loading_pct"]
    row["loss_kw"] = result.loss_kw
    return row


def difference_row(hier: SweepPoint, droop: SweepPoint) -> dict[str, Any]:
    """Hierarchical minus droop at one lambda, like thesis Fig. 2.13/2.14."""
    row: dict[str, Any] = {"lambda": hier.lam, "converged": hier.converged and droop.converged}
    if hier.result is None or droop.result is None:
        return row
    a, b = hier.result, droop.result
    row["frequency_hz.diff"] = a.frequency_hz - b.frequency_hz
    for bus in a.buses:
        other = b.buses[bus["id"]]
        row[f"{bus['id']}.v_pu.diff"] = bus["v_pu"] - other["v_pu"]
        row[f"{bus['id']}.angle_deg.diff"] = bus["angle_deg"] - other["angle_deg"]
    for dg in a.dgs:
        other = b.dgs[dg["id"]]
        row[f"{dg['id']}.p_kw.diff"] = dg["p_kw"] - other["p_kw"]
        row[f"{dg['id']}.q_kvar.diff"] = dg["q_kvar"] - other["q_kvar"]
    row["loss_kw.diff"] = a.loss_kw - b.loss_kw
    return row


@dataclass(frozen=True)
class Violation:
    lam: float
    element: str
    kind: str  # "voltage", "capacity", "line", "convergence"
    detail: str


def first_violations(case: Case, points: Sequence[SweepPoint]) -> list[Violation]:
    """The first lambda at which each bus leaves [vmin, vmax], each unit exceeds s_max_kva,
    each line exceeds s_max_kva, and the first point that fails to converge."""
    limits = {bus["id"]: (bus.get("vmin_pu"), bus.get("vmax_pu")) for bus in case.buses}
    s_max = {dg["id"]: dg.get("s_max_kva") for dg in case.dgs}
    found: dict[tuple[str, str], Violation] = {}
    for point in points:
        result = point.result
        if result is None:
            found.setdefault(("", "convergence"), Violation(point.lam, "", "convergence", point.message))
            continue
        for bus in result.buses:
            low, high = limits.get(bus["id"], (None, None))
            v = bus["v_pu"]
            if (low is not None and v < low - 1e-9) or (high is not None and v > high + 1e-9):
                detail = f"|V| {v:.4f} p.u. outside [{low}, {high}]"
                found.setdefault((bus["id"], "voltage"), Violation(point.lam, bus["id"], "voltage", detail))
        for dg in result.dgs:
            cap = s_max[dg["id"]]
            if cap is not None and dg["s_kva"] > cap + 1e-9:
                detail = f"S {dg['s_kva']:.3f} kVA above s_max_kva {cap:g}"
                found.setdefault((dg["id"], "capacity"), Violation(point.lam, dg["id"], "capacity", detail))
        for line in result.lines:
            loading = line.get("loading_pct")
            if loading is not None and loading == loading and loading > 100.0 + 1e-9:
                detail = f"loading {loading:.1f} % of s_max_kva"
                found.setdefault((line["id"], "line"), Violation(point.lam, line["id"], "line", detail))
    return sorted(found.values(), key=lambda v: (v.lam, v.kind, v.element))
