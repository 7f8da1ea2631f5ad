"""Newton shooting on P(x0) - x0 = 0 (thesis eq. 2.4), matrix-free, and the Floquet
multipliers of the orbit it finds.

The unknowns are the states left once one state per invariant of the model is eliminated
(``mgflow.dynamics.modes.reduction``): the invariants' values are set by the start, the
period map keeps them, and their multipliers at exactly 1 are not the orbit's. Angles
advance by 2 pi per period, which the residual takes off. Each Newton step solves
(Phi - I) dx = -r by GMRES on products Phi v (forward-mode AD through the compiled map),
right-preconditioned by (exp(A T) - I)^-1 of the averaged model, which is what Phi is
without the switching; the forcing term min(0.1, |r|) keeps the convergence quadratic.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from mgflow.dynamics.modes import Reduction
from mgflow.network import FloatArray

Tangent = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]


@dataclass(frozen=True)
class ShootingProblem:
    """The period map and its tangent on full states, the reduction and the angle states."""

    period: Callable[[FloatArray], FloatArray]
    tangent: Tangent  # (x0, v) -> (P(x0), Phi v)
    block_tangent: Callable[[FloatArray, FloatArray], FloatArray]  # (x0, V) -> Phi V, V of FLOQUET_BLOCK columns
    reduction: Reduction
    angle_states: np.ndarray
    preconditioner: FloatArray  # reduced exp(A T), the averaged model's monodromy

    def residual(self, x0: FloatArray, x_t: FloatArray) -> FloatArray:
        r = x_t - x0
        r[self.angle_states] -= 2.0 * np.pi
        return np.asarray(r[self.reduction.kept], dtype=float)


@dataclass
class NewtonReport:
    x0: FloatArray
    converged: bool
    mismatch_history: list[float]
    krylov_iterations: list[int]
    products: int
    residual: FloatArray  # on the full state (zero on the eliminated ones)


def newton(problem: ShootingProblem, x0: FloatArray, tol: float, max_iter: int) -> NewtonReport:
    """Inexact Newton from x0 until max |P(x0) - x0| <= tol (angles taken mod 2 pi)."""
    red = problem.reduction
    x = x0.copy()
    r = problem.residual(x, problem.period(x))
    history, krylov = [float(np.max(np.abs(r)))], []
    lu = scipy.linalg.lu_factor(problem.preconditioner - np.eye(len(red.kept)))
    products = 0
    for _ in range(max_iter):
        if history[-1] <= tol or not np.isfinite(history[-1]):
            break

        def apply(v: FloatArray, x: FloatArray = x) -> FloatArray:
            full = red.basis @ v
            return np.asarray(problem.tangent(x, full)[1][red.kept] - v, dtype=float)

        eta = min(0.1, history[-1])
        step, n_krylov = gmres(apply, -r, lambda v: scipy.linalg.lu_solve(lu, v), eta)
        products += n_krylov
        krylov.append(n_krylov)
        x = x + red.basis @ step
        r = problem.residual(x, problem.period(x))
        history.append(float(np.max(np.abs(r))))
    full = np.zeros(len(x))
    full[red.kept] = r
    return NewtonReport(x, history[-1] <= tol, history, krylov, products, full)


def gmres(
    apply: Callable[[FloatArray], FloatArray],
    b: FloatArray,
    precondition: Callable[[FloatArray], FloatArray],
    rtol: float,
    max_iter: int = 200,
) -> tuple[FloatArray, int]:
    """Right-preconditioned GMRES (modified Gram-Schmidt, no restart) from 0: (x, products)."""
    beta = float(np.linalg.norm(b))
    if beta == 0.0:
        return np.zeros_like(b), 0
    n = len(b)
    m = min(max_iter, n)
    q = np.zeros((n, m + 1))
    h = np.zeros((m + 1, m))
    q[:, 0] = b / beta
    y: np.ndarray = np.zeros(0)
    for j in range(m):
        w = apply(precondition(q[:, j]))
        if not np.all(np.isfinite(w)):  # the map overflowed along q_j: Newton reports it
            return np.full_like(b, np.nan), j + 1
        for i in range(j + 1):
            h[i, j] = q[:, i] @ w
            w = w - h[i, j] * q[:, i]
        h[j + 1, j] = np.linalg.norm(w)
        rhs = np.zeros(j + 2)
        rhs[0] = beta
        y, *_ = np.linalg.lstsq(h[: j + 2, : j + 1], rhs, rcond=None)
        resid = float(np.linalg.norm(h[: j + 2, : j + 1] @ y - rhs))
        if resid <= rtol * beta or h[j + 1, j] <= 1e-14 * beta:
            return precondition(q[:, : j + 1] @ y), j + 1
        q[:, j + 1] = w / h[j + 1, j]
    return precondition(q[:, :m] @ y), m


def floquet(
    problem: ShootingProblem, x0: FloatArray, count: int, tol: float = 1e-10, dense_max: int = 64
) -> tuple[np.ndarray, int]:
    """The ``count`` multipliers of largest modulus of the reduced Phi at the orbit, largest
    first, and the products Phi v taken: Phi whole up to ``dense_max`` reduced states, else
    by Jacobi-Davidson from the dominant invariant subspace of the averaged exp(A T) = E
    (what Phi is without the switching), each Ritz pair's correction
    t = M^-1 r - e M^-1 u with M = E - theta I and e keeping t off u (Olsen's), until every
    residual |Phi u - theta u| is below tol."""
    red = problem.reduction
    n = len(red.kept)

    def images(block: FloatArray) -> FloatArray:
        return np.asarray(problem.block_tangent(x0, red.basis @ block)[red.kept], dtype=float)

    if n <= dense_max:
        mu = np.linalg.eigvals(images(np.eye(n)))
        return mu[np.argsort(-np.abs(mu), kind="stable")][:count], n
    e = problem.preconditioner
    v = _dominant_subspace(e, min(n, count + 6))
    w = images(v)
    products = v.shape[1]
    mu = np.zeros(0, dtype=complex)
    for _ in range(DAVIDSON_ROUNDS):
        theta, y = np.linalg.eig(v.T @ w)
        order = np.argsort(-np.abs(theta), kind="stable")[:count]
        mu = theta[order]
        new = []
        for k in order:
            u, image = v @ y[:, k], w @ y[:, k]
            r = image - theta[k] * u
            if np.linalg.norm(r) <= tol * np.linalg.norm(u) or theta[k].imag < 0.0:
                continue  # converged, or the conjugate of a pair whose other half expands
            lu = scipy.linalg.lu_factor(e - theta[k] * np.eye(n))
            a, b = scipy.linalg.lu_solve(lu, r), scipy.linalg.lu_solve(lu, u)
            t = a - (np.vdot(u, a) / np.vdot(u, b)) * b
            new += [t.real, t.imag] if theta[k].imag > 0.0 else [t.real]
        if not new:
            break
        added = _orthonormal_against(v, np.column_stack(new))
        if not added.shape[1]:
            break
        v, w = np.hstack([v, added]), np.hstack([w, images(added)])
        products += added.shape[1]
    return mu, products


DAVIDSON_ROUNDS = 30


def _orthonormal_against(basis: FloatArray, block: FloatArray) -> FloatArray:
    """The part of ``block`` outside span(basis), orthonormal (twice Gram-Schmidt), with the
    directions that were already inside dropped."""
    kept: list[FloatArray] = []
    for column in block.T:
        for _ in range(2):
            column = column - basis @ (basis.T @ column)
            for q in kept:
                column = column - q * (q @ column)
        norm = np.linalg.norm(column)
        if norm > 1e-10:
            kept.append(column / norm)
    return np.column_stack(kept) if kept else np.zeros((len(block), 0))


def _dominant_subspace(matrix: FloatArray, width: int) -> FloatArray:
    """An orthonormal basis of the invariant subspace of the ``width`` eigenvalues of largest
    modulus (a complex pair kept whole)."""
    moduli = np.sort(np.abs(np.linalg.eigvals(matrix)))[::-1]
    threshold = moduli[min(width, len(moduli)) - 1] * (1.0 - 1e-9)
    _, vectors, kept = scipy.linalg.schur(matrix, output="real", sort=lambda re, im: np.hypot(re, im) >= threshold)
    return np.asarray(vectors[:, :kept], dtype=float)
