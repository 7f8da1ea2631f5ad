"""The power flow against the steady state the averaged model reaches by simulation (thesis
Table 2.6): the model is started from the energised flat point and integrated until its
derivatives vanish, then every node voltage, the frequency and every unit's P and Q are
compared with the Newton power flow of the same case.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mgflow import defaults
from mgflow.case.model import Case
from mgflow.dynamics.builder import build_model
from mgflow.dynamics.model import Model
from mgflow.dynamics.operating_point import accurate_power_flow
from mgflow.dynamics.simulate import DEFAULT_ATOL, DEFAULT_RTOL, initial_point, simulate
from mgflow.errors import ConvergenceError
from mgflow.results import KeyedTable, ResultMethods

# What the issue asks of the averaged model against the power flow.
TOLERANCES = {"v_pu": 1e-5, "angle_deg": 1e-3, "frequency_pu": 1e-6, "pq_pu": 1e-5}
STEADY_DERIVATIVE = 1e-9  # max |dx/dt| (p.u./s) taken as steady state
CHUNK_S = 5.0
VALIDATE_RTOL, VALIDATE_ATOL = 1e-10, 1e-12
# The flat start excites the network's and filters' resonances (4-11 kHz on pss_9dg, decaying
# at 250-2000 1/s), which BDF2 at rtol 1e-10 resolves with steps of 6e-8 s: 200 000 steps
# reached 16 ms. Only the end is compared, not the path to it, so the path is integrated at
# simulate's tolerances until the derivatives fall below this (p.u./s), the last approach to
# the equilibrium at the tight ones.
SETTLE_DERIVATIVE = 1e-6


@dataclass(frozen=True)
class Validation(ResultMethods):
    """The power flow against the simulated steady state; ``buses`` and ``units`` (the
    DGs and the sources) are tables keyed by id with both values and their difference."""

    case_name: str
    buses: KeyedTable
    units: KeyedTable
    frequency_hz: tuple[float, float]  # power flow, simulation
    max_error: Mapping[str, float]
    simulated_s: float
    steps: int
    max_derivative: float
    timings_s: Mapping[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(self.max_error[key] <= tol for key, tol in TOLERANCES.items())

    @property
    def status(self) -> str:
        return "passed" if self.passed else "failed"

    @property
    def wall_s(self) -> float:
        return sum(self.timings_s.values())

    def tables(self) -> Mapping[str, KeyedTable]:
        return {"buses": self.buses, "dgs": self.units}

    def failures(self) -> list[str]:
        return [
            f"{key}: {self.max_error[key]:.3e} > {tol:g}"
            for key, tol in TOLERANCES.items()
            if self.max_error[key] > tol
        ]

    def to_dict(self) -> dict[str, Any]:
        return {
            "case": self.case_name,
            "status": self.status,
            "passed": self.passed,
            "tolerances": TOLERANCES,
            "max_error": dict(self.max_error),
            "frequency_hz": {"power_flow": self.frequency_hz[0], "simulation": self.frequency_hz[1]},
            "simulated_s": self.simulated_s,
            "steps": self.steps,
            "wall_s": self.wall_s,
            "max_derivative": self.max_derivative,
            "buses": self.buses.records(),
            "dgs": self.units.records(),
            "timings_s": dict(self.timings_s),
        }


def _angle_difference_deg(a: float, b: float) -> float:
    return float((a - b + 180.0) % 360.0 - 180.0)


def validate(case: Case, *, t_max_s: float = defaults.VALIDATE_T_MAX_S, model: Model | None = None) -> Validation:
    start = time.perf_counter()
    model = model if model is not None else build_model(case)
    pf = accurate_power_flow(case)
    prepared = time.perf_counter()
    x, z = initial_point(model, "flat")
    p = model.p_nominal
    elapsed, steps, wall = 0.0, 0, 0.0
    derivative = np.inf
    while elapsed < t_max_s:
        rtol, atol = (VALIDATE_RTOL, VALIDATE_ATOL) if derivative < SETTLE_DERIVATIVE else (DEFAULT_RTOL, DEFAULT_ATOL)
        run = simulate(model, CHUNK_S, x0=x, z0=z, p0=p, dt_out_s=CHUNK_S, rtol=rtol, atol=atol)
        x, z = run.x, run.z
        elapsed += CHUNK_S
        steps += run.steps
        wall += run.wall_s
        derivative = float(np.max(np.abs(model.derivatives(x, z, p)[0])))
        if derivative < STEADY_DERIVATIVE:
            break
    else:
        raise ConvergenceError(
            f"the simulation of {case.name or case.source} did not reach a steady state in {t_max_s:g} s "
            f"(max |dx/dt| = {derivative:.2e} p.u./s)"
        )
    table = run.table()
    kw = model.net.s_base_va / 1e3
    buses = []
    for row in pf.buses:
        node = row["id"]
        v_sim, a_sim = float(table[f"{node}.v_pu"][-1]), float(table[f"{node}.angle_deg"][-1])
        buses.append(
            {
                "id": node,
                "v_pu_pf": row["v_pu"],
                "angle_deg_pf": row["angle_deg"],
                "v_pu_sim": v_sim,
                "angle_deg_sim": a_sim,
                "v_error_pu": abs(v_sim - row["v_pu"]),
                "angle_error_deg": abs(_angle_difference_deg(a_sim, row["angle_deg"])),
            }
        )
    units = []
    for row in [*pf.dgs, *pf.sources]:
        element = row["id"]
        p_sim, q_sim = float(table[f"{element}.p_kw"][-1]), float(table[f"{element}.q_kvar"][-1])
        units.append(
            {
                "id": element,
                "p_kw_pf": row["p_kw"],
                "q_kvar_pf": row["q_kvar"],
                "p_kw_sim": p_sim,
                "q_kvar_sim": q_sim,
                "p_error_pu": abs(p_sim - row["p_kw"]) / kw,
                "q_error_pu": abs(q_sim - row["q_kvar"]) / kw,
            }
        )
    f_sim = float(table["frequency_hz"][-1])
    f_nom = float(case.base["f_hz"])
    max_error = {
        "v_pu": max(b["v_error_pu"] for b in buses),
        "angle_deg": max(b["angle_error_deg"] for b in buses),
        "frequency_pu": abs(f_sim - pf.frequency_hz) / f_nom,
        "pq_pu": max((max(u["p_error_pu"], u["q_error_pu"]) for u in units), default=0.0),
    }
    return Validation(
        case_name=case.name,
        buses=KeyedTable.from_rows(buses),
        units=KeyedTable.from_rows(units),
        frequency_hz=(pf.frequency_hz, f_sim),
        max_error=max_error,
        simulated_s=elapsed,
        steps=steps,
        max_derivative=derivative,
        timings_s={"model_and_power_flow": prepared - start, "simulate": wall},
    )
