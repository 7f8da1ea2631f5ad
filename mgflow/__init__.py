"""mgflow: steady state of AC microgrids with droop and hierarchically controlled units."""

from mgflow import cases
from mgflow.case.model import Case
from mgflow.case.reader import load_case
from mgflow.errors import CaseError, ConvergenceError, MgflowError
from mgflow.pf.result import PowerFlowResult
from mgflow.pf.solve import solve, solve_with_q_limits

__version__ = "0.1.0"


def __getattr__(name: str) -> object:
    """``mgflow.pss`` and ``mgflow.compare_methods``, imported on first use: the power
    flow's import stays light."""
    if name == "pss":
        from mgflow.periodic.run import pss

        return pss
    if name == "compare_methods":
        from mgflow.periodic.compare import compare_methods

        return compare_methods
    raise AttributeError(f"module 'mgflow' has no attribute {name!r}")


__all__ = [
    "Case",
    "CaseError",
    "ConvergenceError",
    "MgflowError",
    "PowerFlowResult",
    "cases",
    "compare_methods",
    "load_case",
    "pss",
    "solve",
    "solve_with_q_limits",
]
