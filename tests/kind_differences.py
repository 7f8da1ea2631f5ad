"""A load kind's law differentiated by central differences: the truth its one written
derivative is checked against (tests/test_kinds.py, test_opendss_loads.py, test_zip_load.py)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from mgflow.kinds.base import LoadKind


def central(f: Any, x: float, h: float) -> float:
    return float((f(x + h) - f(x - h)) / (2.0 * h))


def law_differences(
    kind: LoadKind, v: float, nu: float, p: float, q: float, parameters: Sequence[float], h: float = 1e-6
) -> tuple[float, float, float, float]:
    """(dP/d|V|, dQ/d|V|, dP/dnu, dQ/dnu) of ``kind.law`` at (v, nu), as ``kind.derivative`` orders them."""
    return (
        central(lambda x: kind.law(x, nu, p, q, *parameters)[0], v, h),
        central(lambda x: kind.law(x, nu, p, q, *parameters)[1], v, h),
        central(lambda x: kind.law(v, x, p, q, *parameters)[0], nu, h),
        central(lambda x: kind.law(v, x, p, q, *parameters)[1], nu, h),
    )
