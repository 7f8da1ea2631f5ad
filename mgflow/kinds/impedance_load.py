"""The impedance load (a loads[] row with r/x keys, no p_kw/q_kvar): a series R + j w X to
ground, linear, so an entry of the admittance matrix in the power flow and the scan
(``mgflow.network.Assembler``, scaled by a sweep's load factor), a series RL state in the
time domain. Its law and its one written derivative are the series element's
(``mgflow.elements``), in real arithmetic."""

from __future__ import annotations

from typing import Any

from mgflow import elements
from mgflow.elements import Pair


def admittance(r_pu: Any, x_pu: Any, w_pu: Any) -> Pair:
    """Y = 1 / (r + j w x)."""
    return elements.series_admittance(r_pu, x_pu, w_pu)


def admittance_derivative(r_pu: Any, x_pu: Any, w_pu: Any) -> Pair:
    """dY/dw of ``admittance``."""
    return elements.series_admittance_derivative(r_pu, x_pu, w_pu)
