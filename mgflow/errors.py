"""Typed errors. Only ``mgflow.cli`` turns them into exit codes and messages."""

from __future__ import annotations

from dataclasses import dataclass, field


class MgflowError(Exception):
    """Base of every error mgflow raises on purpose."""


@dataclass
class CaseError(MgflowError):
    """Bad input: names the file, the table, the row id and the key where known."""

    message: str
    file: str | None = None
    table: str | None = None
    row: str | None = None
    key: str | None = None
    also: list[CaseError] = field(default_factory=list)

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def where(self) -> str:
        parts = []
        if self.file:
            parts.append(self.file)
        place = self.table or ""
        if self.row is not None:
            place += f"[{self.row}]"
        if self.key:
            place += f".{self.key}" if place else self.key
        if place:
            parts.append(place)
        return ": ".join(parts)

    def __str__(self) -> str:
        where = self.where()
        return f"{where}: {self.message}" if where else self.message


class UnbalancedCaseError(CaseError):
    """A case the balanced reader refuses because it holds unbalanced keys: bad input to the
    balanced studies (exit 2, as any CaseError), the phase-coordinate path's case to ``solve``."""


@dataclass
class ConvergenceError(MgflowError):
    """The Newton iteration did not reach the tolerance; no solution is returned."""

    message: str
    iterations: int = 0
    mismatch_history: list[float] = field(default_factory=list)
    worst_equation: str | None = None
    worst_mismatch: float | None = None
    elapsed_s: float = 0.0  # the iteration's time until it stopped
    times_s: list[float] = field(default_factory=list)  # since its start, at each mismatch

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        text = self.message
        if self.worst_equation is not None and self.worst_mismatch is not None:
            text += f"; worst equation: {self.worst_equation}, mismatch {self.worst_mismatch:.3e} p.u."
        return text


@dataclass
class _MessageError(MgflowError):
    """An error that is its message."""

    message: str

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        return self.message


@dataclass
class InfeasibleError(_MessageError):
    """The optimal power flow has no solution, or its solver failed."""

    status: str = "infeasible"


class EnvironmentFaultError(_MessageError):
    """Not the input but the machine: an output path that cannot be written, a full disk,
    an unreachable scheduler, a missing optional dependency."""


class CheckFailedError(_MessageError):
    """A result that does not hold when recomputed (mgflow check, mgflow validate), or a
    batch with failed scenarios."""


class LimitsCrossedError(_MessageError):
    """A sweep crossed a limit that --fail-on asked to fail on."""


class UnstableError(_MessageError):
    """An operating point whose small-signal model has a mode in the right half-plane."""


class SingularMatrixError(MgflowError):
    """A linear solve met a singular matrix (a Newton step has no direction)."""
