"""A second, independent EOPF: scipy's SLSQP over kp, kq and v_set with the Newton power
flow inside (the approach of the thesis, which used MATLAB's fmincon). Slow, but it shares
nothing with the CasADi model except the case: tests compare the two optima, benchmarks
use it as the anchor."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from mgflow.case.model import Case
from mgflow.network import FloatArray
from mgflow.opf.model import decision_box
from mgflow.opf.optimize import objective_terms
from mgflow.pf.result import PowerFlowResult
from mgflow.pf.solve import solve

KEYS = ("kp", "kq", "v_set_pu")


@dataclass(frozen=True)
class ReferenceOptimum:
    success: bool
    message: str
    objective: float
    settings: list[tuple[str, str, float]]
    evaluations: int


def optimize_slsqp(case: Case, ftol: float = 1e-14) -> ReferenceOptimum:
    ids = [dg["id"] for dg in case.dgs]
    nominal = {key: np.array([dg[key] for dg in case.dgs], dtype=float) for key in KEYS}
    boxes = {key: decision_box(case, key, nominal[key]) for key in KEYS}
    # kp and kq scaled to the geometric middle of their box, as the NLP does.
    scale = {key: np.sqrt(lo * hi) if key != "v_set_pu" else np.ones(len(ids)) for key, (lo, hi) in boxes.items()}
    weights = case.opf_settings["weights"]
    s_max = np.array([dg.get("s_max_kva") or np.inf for dg in case.dgs], dtype=float)
    cache: dict[bytes, PowerFlowResult] = {}

    def settings(z: FloatArray) -> list[tuple[str, str, float]]:
        parts = np.split(z, len(KEYS))
        return [(u, key, float(parts[j][k] * scale[key][k])) for j, key in enumerate(KEYS) for k, u in enumerate(ids)]

    def power_flow(z: FloatArray) -> PowerFlowResult:
        key = z.tobytes()
        if key not in cache:
            cache[key] = solve(case.with_values(settings(z)), tol=1e-12)
        return cache[key]

    def objective(z: FloatArray) -> float:
        f_eta, f_v, _, _ = objective_terms(case, power_flow(z))
        return float(weights["efficiency"] * f_eta + weights["voltage"] * f_v)

    def capacity(z: FloatArray) -> FloatArray:
        pf = power_flow(z)
        margin: FloatArray = np.minimum(s_max - np.array([pf.dgs[u]["s_kva"] for u in ids]), 1e6)
        return margin

    z0 = np.concatenate([nominal[key] / scale[key] for key in KEYS])
    bounds = [(lo / s, hi / s) for key in KEYS for lo, hi, s in zip(*boxes[key], scale[key], strict=True)]
    found = minimize(  # type: ignore[call-overload]
        objective,
        z0,
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": capacity}],
        options={"ftol": ftol, "maxiter": 500},
    )
    return ReferenceOptimum(bool(found.success), str(found.message), float(found.fun), settings(found.x), len(cache))
