"""The bus shunt (buses[].gs_kw, bs_kvar): a conductance and a susceptance whose value at f*
b follows its sign, a capacitor's (b > 0) B = w b, a reactor's (b < 0, an inductance:
1 / (j w L) = j b / w) B = b / w. Real arithmetic on (real, imaginary) pairs, like
``mgflow.elements``; b is data (numbers), w may be a symbol (the EOPF's nu), w > 0 (a
reactor has no admittance at w = 0: the stationary frame carries it as a state or not at
all). The power flow and the scan assemble it (``mgflow.network.Assembler``), the EOPF
and the time domain stamp it."""

from __future__ import annotations

from typing import Any

from mgflow.elements import Pair


def admittance(g_pu: Any, b_pu: Any, w_pu: Any) -> Pair:
    """Y = g + j B(w)."""
    capacitive, inductive = signed_parts(b_pu)
    return g_pu, w_pu * capacitive + inductive / w_pu


def admittance_derivative(b_pu: Any, w_pu: Any) -> Pair:
    """dY/dw of ``admittance`` (its conductance does not depend on w)."""
    capacitive, inductive = signed_parts(b_pu)
    return 0.0, capacitive - inductive / (w_pu * w_pu)


def signed_parts(b_pu: Any) -> Pair:
    """(max(b, 0), min(b, 0)), the capacitor and the reactor, by arithmetic, for numbers,
    numpy arrays and CasADi matrices."""
    magnitude = abs(b_pu)
    return 0.5 * (b_pu + magnitude), 0.5 * (b_pu - magnitude)
