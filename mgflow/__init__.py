"""mgflow: steady state of AC microgrids with droop and hierarchically controlled units."""

from mgflow import cases
from mgflow.case.model import Case
from mgflow.case.reader import load_case
from mgflow.errors import CaseError, ConvergenceError, MgflowError
from mgflow.pf.result import PowerFlowResult
from mgflow.pf.solve import solve, solve_with_q_limits

__version__ = "0.1.0"

__all__ = [
    "Case",
    "CaseError",
    "ConvergenceError",
    "MgflowError",
    "PowerFlowResult",
    "cases",
    "load_case",
    "solve",
    "solve_with_q_limits",
]
