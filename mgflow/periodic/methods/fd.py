"""Finite differences (thesis ch. 2.1.6): the orbit as K states x_0 ... x_{K-1}, one at each
carrier period's start (K = m_f, each step one carrier of the same integrator), with
x_{c+1} = C(x_c) and x_0 = C(x_{K-1}) (angles a turn on), solved by one sparse Newton on
all of them at once. Its Jacobian is block bidiagonal and cyclic, a carrier's transition
matrix a block (independent tasks); Phi is never formed, so FD gives no Floquet
multipliers. The mismatch reported is the largest of the K steps' residuals."""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from mgflow.network import FloatArray
from mgflow.periodic.methods.base import Machinery
from mgflow.periodic.methods.carriers import carrier_matrices
from mgflow.periodic.shooting import NewtonReport


def solve(m: Machinery, x0: FloatArray, tol: float, max_iter: int) -> NewtonReport:
    start = time.perf_counter()
    red = m.problem.reduction
    basis = red.basis.toarray()
    n_k, k_steps = basis.shape[1], m.m_f
    states = m.carrier_starts(x0)  # the start integrated: the steps' first guess
    history, times, cycles = [], [], 0.0
    r = np.zeros(0)
    for _ in range(max_iter + 1):
        r = _residual(m, states, _images(m, states))
        cycles += 1.0
        history.append(float(np.max(np.abs(r))))
        times.append(time.perf_counter() - start)
        if history[-1] <= tol or not math.isfinite(history[-1]) or len(history) > max_iter:
            break
        blocks = [c[red.kept] for c in carrier_matrices(m, states, "exact", basis)]
        step = scipy.sparse.linalg.spsolve(_jacobian(blocks, n_k, k_steps), -r)
        states = [x + basis @ step[c * n_k : (c + 1) * n_k] for c, x in enumerate(states)]
    full = np.zeros(len(x0))
    full[red.kept] = r.reshape(k_steps, n_k)[np.argmax(np.max(np.abs(r.reshape(k_steps, n_k)), axis=1))]
    return NewtonReport(
        states[0], history[-1] <= tol, history, [], len(history) * n_k, full, times_s=times, cycles=cycles
    )


def _images(m: Machinery, states: list[FloatArray]) -> list[FloatArray]:
    """Each carrier's end from its start."""
    outputs = m.run("carrier", [(x, k * m.carrier_s, m.p) for k, x in enumerate(states)])
    return [out[0].ravel() for out in outputs]


def _residual(m: Machinery, states: list[FloatArray], images: list[FloatArray]) -> FloatArray:
    """C(x_c) - x_{c+1} on the kept states, the last against x_0 a turn on."""
    kept, angles = m.problem.reduction.kept, m.problem.angle_states
    parts = []
    for c, image in enumerate(images):
        following = states[(c + 1) % len(states)].copy()
        if c == len(states) - 1:
            following[angles] += 2.0 * math.pi
        parts.append((image - following)[kept])
    return np.concatenate(parts)


def _jacobian(blocks: list[FloatArray], n_k: int, k_steps: int) -> scipy.sparse.csc_matrix:
    """d r_c / d y_c = C_c (kept rows), d r_c / d y_{c+1} = -I, cyclic."""
    rows: list[list[scipy.sparse.csc_matrix | None]] = [[None] * k_steps for _ in range(k_steps)]
    minus = -scipy.sparse.identity(n_k, format="csc")
    for c in range(k_steps):
        rows[c][c] = scipy.sparse.csc_matrix(blocks[c])
        following = (c + 1) % k_steps
        current = rows[c][following]
        rows[c][following] = minus if current is None else current + minus
    return scipy.sparse.csc_matrix(scipy.sparse.bmat(rows, format="csc"))
