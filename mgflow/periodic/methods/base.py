"""What every method of ``mgflow pss --method`` shares: the machinery it is given (the one
period map, its compiled functions and an executor for independent tasks) and Newton on a
dense transition matrix, which the methods differ only in how they form."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from mgflow.network import FloatArray
from mgflow.periodic.compiled import load_library
from mgflow.periodic.shooting import NewtonReport, ShootingProblem
from mgflow.periodic.steps import BLOCK
from mgflow.periodic.tasks import Call, Executor, Library


@dataclass(frozen=True)
class Machinery:
    """A case's period map as the methods use it."""

    problem: ShootingProblem
    p: FloatArray
    carrier_s: float
    m_f: int
    tasks: Executor
    library: Callable[[str], Library]  # a compiled function's library (compiled on first use)
    max_cycles: int  # brute force's cap
    symmetry: FloatArray | None = None  # S of x(t + T/2) = S x(t) where the case has half-wave symmetry
    half_wave: str = ""  # why it has none
    on_cycle: Callable[[int, int], None] | None = None  # (periods done, at most): brute force's progress
    x_pf: FloatArray = field(default_factory=lambda: np.zeros(0))  # the power-flow point (a method's set-up reads it)
    switched: bool = False  # whether a bridge of the case switches

    def carrier_starts(self, x: FloatArray) -> list[FloatArray]:
        """The state at each carrier period's start over one period from x."""
        library = self.library("carrier")
        carrier = load_library(library.name, library.path)
        states = [x]
        for c in range(self.m_f - 1):
            states.append(np.asarray(carrier(states[-1], c * self.carrier_s, self.p), dtype=float).ravel())
        return states

    def run(self, name: str, calls: list[Call]) -> list[list[FloatArray]]:
        return self.tasks.run(self.library(name), calls)


PHI_REUSE_PU = 1e-5  # a Phi formed at an iterate within this of the orbit gives its multipliers


@dataclass(frozen=True)
class Spectrum:
    """The Floquet multipliers a method gives at the orbit it found, largest first."""

    multipliers: np.ndarray
    products: int = 0  # products Phi v they took beyond Newton's
    residual: float = 0.0  # the largest relative residual of their eigenpairs (Krylov)
    phi_mismatch_pu: float | None = None  # the mismatch of the iterate the Phi was formed at (0: the orbit)


SpectrumOf = Callable[[Machinery, NewtonReport, int], Spectrum]


def no_spectrum(m: Machinery, report: NewtonReport, count: int) -> Spectrum:
    """A method that forms no Phi (fd, bf): no multipliers."""
    del m, report, count
    return Spectrum(np.zeros(0, dtype=complex))


def spectrum_of_phi(multipliers: Callable[[Machinery, FloatArray, FloatArray | None], np.ndarray]) -> SpectrumOf:
    """Every multiplier of a method that forms Phi (``multipliers(m, x, phi)``: from the Phi
    given, else formed at x). The Phi formed at Newton's last iterate serves where that
    iterate was within PHI_REUSE_PU of the orbit (thesis Table 4.4, Fig. 4.3: the multipliers
    of an iterate at 8e-5 differ from the orbit's by 1e-5), else it is formed at the orbit."""

    def spectrum(m: Machinery, report: NewtonReport, count: int) -> Spectrum:
        del count  # every multiplier
        reused = report.phi is not None and report.phi_mismatch <= PHI_REUSE_PU
        mu = multipliers(m, report.x0, report.phi if reused else None)
        return Spectrum(mu, phi_mismatch_pu=report.phi_mismatch if reused else 0.0)

    return spectrum


@dataclass(frozen=True)
class Linearised:
    """A method's answer at an iterate: the residual's Jacobian on the kept states and what
    forming it cost."""

    jacobian: FloatArray
    phi: FloatArray  # the map's transition matrix it came from
    cycles: float  # periods of the state integrated
    directions: int  # directions carried through a period beside the state


def dense_newton(
    problem: ShootingProblem,
    x0: FloatArray,
    tol: float,
    max_iter: int,
    linearise: Callable[[FloatArray], Linearised],
    residual: Callable[[FloatArray], FloatArray] | None = None,
    residual_cycles: float = 1.0,
) -> NewtonReport:
    """Newton from x0 with the Jacobian ``linearise`` forms, until max |r| <= tol or an
    iterate leaves ``problem.within``; r is the periodicity residual unless given."""
    if residual is None:

        def residual(x: FloatArray) -> FloatArray:
            return problem.residual(x, problem.period(x))

    start = time.perf_counter()
    red = problem.reduction
    x = x0.copy()
    r = residual(x)
    history, times, cycles, directions = [float(np.max(np.abs(r)))], [time.perf_counter() - start], residual_cycles, 0
    phi, phi_mismatch = None, math.inf
    for _ in range(max_iter):
        if history[-1] <= tol or not math.isfinite(history[-1]):
            break
        lin = linearise(x)
        phi, phi_mismatch = lin.phi, history[-1]
        cycles, directions = cycles + lin.cycles, directions + lin.directions
        x = x + red.basis @ scipy.linalg.solve(lin.jacobian, -r)
        if not problem.within(x):
            return NewtonReport(x, False, history, [], 0, np.zeros(len(x)), outside=True, times_s=times, cycles=cycles)
        r = residual(x)
        cycles += residual_cycles
        history.append(float(np.max(np.abs(r))))
        times.append(time.perf_counter() - start)
    full = np.zeros(len(x))
    full[red.kept] = r
    return NewtonReport(
        x,
        history[-1] <= tol,
        history,
        [],
        directions,
        full,
        times_s=times,
        cycles=cycles,
        phi=phi,
        phi_mismatch=phi_mismatch,
    )


Solve = Callable[[Machinery, FloatArray, float, int], NewtonReport]


def shooting_with(
    transition: Callable[[Machinery, FloatArray], FloatArray],
    cost: Callable[[Machinery, FloatArray], tuple[float, int]],
) -> Solve:
    """Newton on the periodicity with the Phi ``transition`` forms at each iterate, which
    takes ``cost``: (periods of the state integrated, directions carried through one)."""

    def solve(m: Machinery, x0: FloatArray, tol: float, max_iter: int) -> NewtonReport:
        def linearise(x: FloatArray) -> Linearised:
            phi = transition(m, x)
            return Linearised(periodicity(phi), phi, *cost(m, x))

        return dense_newton(m.problem, x0, tol, max_iter, linearise)

    return solve


def padded_blocks(columns: FloatArray) -> list[FloatArray]:
    """The columns BLOCK at a time, the last padded with zeros (the block tangents' width)."""
    n, width = columns.shape
    blocks = [columns[:, first : first + BLOCK] for first in range(0, width, BLOCK)]
    return [np.hstack([b, np.zeros((n, BLOCK - b.shape[1]))]) for b in blocks]


def periodicity(jacobian_of_map: FloatArray) -> FloatArray:
    """The Jacobian of P(x) - x from Phi's."""
    return jacobian_of_map - np.eye(len(jacobian_of_map))


def multipliers_of(phi: FloatArray) -> np.ndarray:
    """Every eigenvalue of Phi, largest modulus first."""
    mu = np.linalg.eigvals(phi)
    return mu[np.argsort(-np.abs(mu), kind="stable")]
