"""Complex arithmetic on pairs of CasADi scalars: the dq equations read as phasor equations."""

from __future__ import annotations

from typing import Any

import casadi as ca


class Cx:
    """re + j im with re, im CasADi expressions (or floats)."""

    __slots__ = ("im", "re")

    def __init__(self, re: Any, im: Any) -> None:
        self.re = re
        self.im = im

    @staticmethod
    def of(value: complex) -> Cx:
        return Cx(float(value.real), float(value.imag))

    def __add__(self, other: Cx) -> Cx:
        return Cx(self.re + other.re, self.im + other.im)

    def __sub__(self, other: Cx) -> Cx:
        return Cx(self.re - other.re, self.im - other.im)

    def __neg__(self) -> Cx:
        return Cx(-self.re, -self.im)

    def __mul__(self, other: Cx | complex | float | Any) -> Cx:
        if isinstance(other, Cx):
            return Cx(self.re * other.re - self.im * other.im, self.re * other.im + self.im * other.re)
        if isinstance(other, complex):
            return self * Cx.of(other)
        return Cx(self.re * other, self.im * other)

    __rmul__ = __mul__

    def conj(self) -> Cx:
        return Cx(self.re, -self.im)

    def j(self) -> Cx:
        """Multiplied by j: a quarter turn forward."""
        return Cx(-self.im, self.re)

    def abs2(self) -> Any:
        return self.re * self.re + self.im * self.im

    def abs(self) -> Any:
        return ca.sqrt(self.abs2())

    def rotated(self, angle_rad: Any) -> Cx:
        """Multiplied by exp(j angle)."""
        return self * Cx(ca.cos(angle_rad), ca.sin(angle_rad))

    def power_with(self, current: Cx) -> tuple[Any, Any]:
        """(P, Q) = v conj(i), self being v."""
        return self.re * current.re + self.im * current.im, self.im * current.re - self.re * current.im


ZERO = Cx(0.0, 0.0)
