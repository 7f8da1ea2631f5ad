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

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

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
    parallel_columns: int = 8  # columns of Phi V that take the time of one (blocks on threads)
    # where the map holds: a droop island's map follows its units' carriers only so far
    # from the angles it was built at (``interleaved.lock_drift_s``)
    within: Callable[[FloatArray], bool] = lambda x: True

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
    outside: bool = False  # stopped at x0, an iterate outside the map's domain (not evaluated)
    times_s: list[float] = field(default_factory=list)  # since the start, at each mismatch
    cycles: float = 0.0  # periods of the state integrated
    note: str = ""  # what the method adds to a failure's message
    # the last transition matrix a dense method formed (of the map, or of the half-period
    # map for end) and the mismatch of the iterate it was formed at
    phi: FloatArray | None = None
    phi_mismatch: float = math.inf


def newton(problem: ShootingProblem, x0: FloatArray, tol: float, max_iter: int) -> NewtonReport:
    """Inexact Newton from x0 until max |P(x0) - x0| <= tol (angles taken mod 2 pi), or
    until an iterate leaves ``problem.within`` (returned unevaluated, ``outside``)."""
    start = time.perf_counter()
    red = problem.reduction
    x = x0.copy()
    r = problem.residual(x, problem.period(x))
    history, krylov, times = [float(np.max(np.abs(r)))], [], [time.perf_counter() - start]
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
        if not problem.within(x):
            return NewtonReport(
                x, False, history, krylov, products, np.zeros(len(x)), outside=True, times_s=times, cycles=len(history)
            )
        r = problem.residual(x, problem.period(x))
        history.append(float(np.max(np.abs(r))))
        times.append(time.perf_counter() - start)
    full = np.zeros(len(x))
    full[red.kept] = r
    return NewtonReport(x, history[-1] <= tol, history, krylov, products, full, times_s=times, cycles=len(history))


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
) -> tuple[np.ndarray, int, float]:
    """The ``count`` multipliers of largest modulus of the reduced Phi at the orbit, largest
    first, the products Phi v taken and the largest relative residual |Phi y - mu y| / |y|
    of their eigenvectors (0 for Phi whole; above tol when the rounds ran out, which the
    result reports): Phi whole up to ``dense_max`` reduced states, else
    by a block Jacobi-Davidson iteration from the dominant invariant subspace of the averaged
    exp(A T) = E (what Phi is without the switching, to about 1 %).

    The block holds E's dominant multipliers down to the first gap, so that no cluster is
    cut (pss_9dg has 21 within 2 % below 0.977, its 10th and 11th 2e-5 apart). Each round
    takes the Schur vectors Q of the largest credible Ritz values (``_ritz_schur``: a
    multiplier the switching creates, as pss_3dg's -1.21 + 0.46j, is found too), solves the Sylvester
    equation (I - QQ*) E Z - Z T = -(Phi Q - Q T) with Z orthogonal to Q for the whole
    block (well posed inside the cluster, where one Ritz pair at a time is not), and adds
    the corrections of the ``count`` dominant eigenvectors (and of the next ones, as many as
    the parallel call of Phi V has room for), until their residuals are below tol."""
    red = problem.reduction
    n = len(red.kept)

    def images(block: FloatArray) -> FloatArray:
        return np.asarray(problem.block_tangent(x0, red.basis @ block)[red.kept], dtype=float)

    if n <= dense_max:
        mu = np.linalg.eigvals(images(np.eye(n)))
        return mu[np.argsort(-np.abs(mu), kind="stable")][:count], n, 0.0
    e = problem.preconditioner
    averaged = np.linalg.eigvals(e)
    averaged = averaged[np.argsort(-np.abs(averaged), kind="stable")]
    width = _block_width(np.abs(averaged), count)
    v = _dominant_subspace(e, np.abs(averaged), width)
    w = images(v)
    products = v.shape[1]
    mu, worst = np.zeros(0, dtype=complex), np.inf
    for _ in range(DAVIDSON_ROUNDS):
        q, t, r = _ritz_schur(v, w, width)
        theta, s_vectors = scipy.linalg.eig(t)
        top = np.argsort(-np.abs(theta), kind="stable")[:count]
        mu = theta[top]
        # Phi (Q s) - theta Q s = R s for each eigenvector s of T
        residuals = np.linalg.norm(r @ s_vectors[:, top], axis=0) / np.linalg.norm(q @ s_vectors[:, top], axis=0)
        worst = float(np.max(residuals))
        if worst <= tol:
            break
        # The corrections of every Ritz vector of the block, the dominant first, as many as
        # the count's need rounded up to what one parallel call of Phi V takes anyway.
        order = np.argsort(-np.abs(theta), kind="stable")
        z = _sylvester_correction(e, q, t, r) @ s_vectors[:, order]
        needed = _orthonormal_against(v, _parts(z[:, :count][:, residuals > tol])).shape[1]
        added = _orthonormal_against(v, _parts(z))[:, : _rounded_up(needed, problem.parallel_columns)]
        if not added.shape[1]:
            break
        v, w = np.hstack([v, added]), np.hstack([w, images(added)])
        products += added.shape[1]
    return mu, products, worst


def _parts(z: np.ndarray) -> FloatArray:
    """The real and imaginary parts of each column of z over the column's length: a
    correction is as small as the residual it corrects, and its parts are new directions
    or not by their share of it (by their absolute size the last corrections were taken
    for directions already there, and the iteration stopped above tol), the imaginary
    part of a real vector's (its rounding) not."""
    lengths = np.linalg.norm(z, axis=0)
    scaled = z / np.where(lengths > 0.0, lengths, 1.0)
    return np.column_stack([part for k in range(z.shape[1]) for part in (scaled[:, k].real, scaled[:, k].imag)])


def _rounded_up(columns: int, step: int) -> int:
    return -(-columns // step) * step


def _block_width(moduli: FloatArray, count: int) -> int:
    """At least ``count`` multipliers (moduli largest first), extended down to the first
    gap (the next below GAP of the last): a block that ends inside a cluster makes its
    correction singular."""
    width = min(count, len(moduli))
    while width < min(len(moduli), 4 * count) and moduli[width] > GAP * moduli[width - 1]:
        width += 1
    return width


GAP = 0.9


def _ritz_schur(v: FloatArray, w: FloatArray, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Schur vectors Q (n x k) of the k >= width Ritz values of span(v) of largest
    modulus among the credible ones (a conjugate pair kept whole), their triangle T and the
    residual Phi Q - Q T. A non-normal Phi has spurious Ritz values far outside its spectrum
    until the basis is nearly invariant; their residuals give them away."""
    h = v.T @ w
    theta, y = np.linalg.eig(h)
    residual = np.linalg.norm(w @ y - v @ (y * theta), axis=0) / np.linalg.norm(y, axis=0)
    credible = residual <= CREDIBLE * np.abs(theta)
    ranked = np.where(credible, np.abs(theta), -np.inf)
    order = np.argsort(-ranked, kind="stable")
    if np.count_nonzero(credible) < width:  # too few: rank them all by modulus
        order = np.argsort(-np.abs(theta), kind="stable")
    chosen = theta[order[: min(width, len(theta))]]
    chosen = np.concatenate([chosen, chosen.conj()])
    scale = float(np.max(np.abs(theta)))

    def picked(re: float, im: float) -> bool:
        return bool(np.min(np.abs(chosen - complex(re, im))) <= 1e-9 * scale)

    t, u, k = scipy.linalg.schur(h, output="real", sort=picked)
    triangle, vectors = scipy.linalg.rsf2csf(t, u)  # the chosen still leading
    q = v @ vectors[:, :k]
    return q, triangle[:k, :k], w @ vectors[:, :k] - q @ triangle[:k, :k]


CREDIBLE = 0.01  # a Ritz value whose residual exceeds a hundredth of it is not yet one of Phi's


def _sylvester_correction(m: FloatArray, q: np.ndarray, t: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Z orthogonal to Q with (I - QQ*) M Z - Z T = -R, T upper triangular: column by column,
    each a bordered solve [M - t_jj I, Q; Q*, 0] (no projector formed)."""
    n, k = q.shape
    z = np.zeros((n, k), dtype=complex)
    border = np.zeros((n + k, n + k), dtype=complex)
    border[:n, n:] = q
    border[n:, :n] = q.conj().T
    for j in range(k):
        border[:n, :n] = m - t[j, j] * np.eye(n)
        rhs = np.concatenate([-r[:, j] + z[:, :j] @ t[:j, j], np.zeros(k)])
        z[:, j] = np.linalg.solve(border, rhs)[:n]
    return z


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


def _dominant_subspace(matrix: FloatArray, moduli: FloatArray, width: int) -> FloatArray:
    """An orthonormal basis of the invariant subspace of the ``width`` eigenvalues of largest
    modulus (``moduli``: the matrix's, largest first; a complex pair kept whole)."""
    threshold = moduli[min(width, len(moduli)) - 1] * (1.0 - 1e-9)
    _, vectors, kept = scipy.linalg.schur(matrix, output="real", sort=lambda re, im: np.hypot(re, im) >= threshold)
    return np.asarray(vectors[:, :kept], dtype=float)
