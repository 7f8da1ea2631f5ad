"""Small-signal modes of the averaged model at an operating point.

A = f_x - f_z g_z^-1 g_x, with the algebraic network voltages eliminated. The model keeps
some linear combinations of states constant (Kirchhoff's law at the nodes where only
inductive branches meet; in an island under secondary control, the sum of the frequency
integrator and the PLL angle, which fixes the angle reference) and turns others with the
frame (the flux of a loop of lossless branches). Each gives a structural eigenvalue of real
part exactly zero (0, or +-j omega* for a loop's flux) that says nothing about stability: A is
restricted to the subspace where those combinations stay zero, which A maps into itself, by
eliminating one state per combination. What is left is judged by ``mgflow.dynamics.stability``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from mgflow.dynamics.builder import lossless_loops
from mgflow.dynamics.model import Model
from mgflow.dynamics.stability import Verdict, growth, verdict
from mgflow.network import FloatArray, IntArray
from mgflow.results import KeyedTable, ResultMethods


@dataclass(frozen=True)
class Reduction:
    kept: IntArray  # states that stay
    basis: scipy.sparse.csc_matrix  # x = basis @ x_kept for states that respect the invariants


Blocks = tuple[scipy.sparse.csc_matrix, scipy.sparse.csc_matrix, scipy.sparse.csc_matrix, scipy.sparse.csc_matrix]


def state_matrix(model: Model, x: FloatArray, z: FloatArray, p: FloatArray) -> FloatArray:
    """A = f_x - f_z g_z^-1 g_x, dense."""
    return _eliminated(model.jacobian_blocks(x, z, p))


def _eliminated(blocks: Blocks) -> FloatArray:
    fx, fz, gx, gz = blocks
    if not gz.shape[0]:
        return np.asarray(fx.toarray(), dtype=float)
    eliminated = scipy.sparse.linalg.splu(gz).solve(gx.toarray())
    return np.asarray(fx.toarray() - fz @ eliminated, dtype=float)


def reduction(model: Model) -> Reduction:
    """One state eliminated per invariant. Each invariant involves a few states (the
    currents meeting at a node), so the pivots are chosen among those columns alone and the
    basis is sparse: identity on the kept states, -C_p^-1 C_k on the eliminated ones."""
    n = model.n_x
    c = model.invariant_matrix()
    if not len(c):
        return Reduction(np.arange(n, dtype=np.int64), scipy.sparse.identity(n, format="csc"))
    touched = np.flatnonzero(np.any(c != 0.0, axis=0))
    # Column-pivoted QR picks, for each invariant, a state it can be solved for.
    _, _, perm = scipy.linalg.qr(c[:, touched], pivoting=True)
    pivots = np.sort(touched[perm[: len(c)]])
    kept = np.setdiff1d(np.arange(n), pivots).astype(np.int64)
    position = np.full(n, -1, dtype=np.int64)
    position[kept] = np.arange(len(kept))
    others = np.setdiff1d(touched, pivots)
    solved = -np.linalg.solve(c[:, pivots], c[:, others])  # (eliminated, kept states they depend on)
    rows, cols = np.nonzero(solved)
    basis = scipy.sparse.csc_matrix(
        (
            np.concatenate([np.ones(len(kept)), solved[rows, cols]]),
            (np.concatenate([kept, pivots[rows]]), np.concatenate([np.arange(len(kept)), position[others[cols]]])),
        ),
        shape=(n, len(kept)),
    )
    return Reduction(kept, basis)


def reduced_state_matrix(a: FloatArray, red: Reduction) -> FloatArray:
    """A restricted to the states that respect the invariants: A[kept] @ basis (exact, as A
    maps the invariants' null space into itself)."""
    return np.asarray((red.basis.T @ a[red.kept].T).T, dtype=float)


# Up to this many reduced states every eigenvector comes with the eigenvalues (LAPACK, at
# about three times their cost); above, each listed mode's by one sparse LU.
DENSE_VECTORS_MAX_STATES = 500

Vectors = Callable[[int], tuple[np.ndarray, np.ndarray]]  # mode -> (right v, left row w)


class _DenseVectors:
    """The eigenvectors LAPACK gave with the eigenvalues, in the modes' order."""

    def __init__(self, right: np.ndarray, left_rows: np.ndarray) -> None:
        self.right, self.left_rows = right, left_rows

    def __call__(self, mode: int) -> tuple[np.ndarray, np.ndarray]:
        return self.right[:, mode], self.left_rows[:, mode]


class _SparseVectors:
    """The right and left eigenvectors of the reduced A for one mode, by inverse iteration
    on the sparse pencil J - lambda E (J = [[P f_x B, P f_z], [g_x B, g_z]], E = diag(I, 0)):
    one sparse LU per mode asked for, instead of every vector of the dense A."""

    def __init__(self, jacobian: Blocks, red: Reduction, eigenvalues: np.ndarray) -> None:
        self.eigenvalues = eigenvalues
        fx, fz, gx, gz = jacobian
        blocks = [[fx[red.kept] @ red.basis, fz[red.kept]], [gx @ red.basis, gz]]
        self.j = scipy.sparse.csc_matrix(scipy.sparse.bmat(blocks, dtype=complex))
        self.n_kept = len(red.kept)
        n = self.j.shape[0]
        self.e = scipy.sparse.csc_matrix(scipy.sparse.diags(np.r_[np.ones(self.n_kept), np.zeros(n - self.n_kept)]))

    def __call__(self, mode: int) -> tuple[np.ndarray, np.ndarray]:
        """(right v, left w) on the reduced states, A v = lambda v and w A = lambda w."""
        # a shift a hair off the eigenvalue: the LU stays regular, and two steps from a
        # fixed start converge to the eigenvector (the error shrinks by 1e-10 / gap each)
        value = complex(self.eigenvalues[mode])
        shift = value + 1e-10 * max(1.0, abs(value))
        shifted = scipy.sparse.csc_matrix(self.j - self.e * shift)
        start = np.random.default_rng(0).normal(size=self.j.shape[0]).astype(complex)
        vectors = []
        for matrix in (shifted, shifted.T.tocsc()):  # right, then left (y^T (J - s E) = 0)
            lu = scipy.sparse.linalg.splu(matrix)
            y = start
            for _ in range(2):
                y = lu.solve(self.e @ y)
                y = y / np.linalg.norm(y)
            vectors.append(y[: self.n_kept])
        return vectors[0], vectors[1]


@dataclass(frozen=True)
class Modes(ResultMethods):
    """The eigenvalues of the reduced state matrix with their participation factors,
    computed for a mode when asked for (``participation_of``; ``participation`` is the
    whole (state, mode) matrix, every mode's computed); the ``modes`` table lists one of
    each conjugate pair, rightmost first, keyed by its rank."""

    eigenvalues: np.ndarray  # complex, sorted by real part, largest first
    vectors: Vectors = field(repr=False, compare=False)
    state_names: list[str]
    n_structural: int  # structural modes removed (0, or +-j omega* nu for a loop flux)
    case_name: str = ""
    timings_s: Mapping[str, float] = field(default_factory=dict)
    _participation: dict[int, np.ndarray] = field(default_factory=dict, repr=False, compare=False)

    @property
    def participation(self) -> np.ndarray:
        """p_ki for every state k and mode i, complex; each column sums to one."""
        columns = [self.participation_of(i) for i in range(len(self.eigenvalues))]
        return np.column_stack(columns) if columns else np.zeros((len(self.state_names), 0), dtype=complex)

    def participation_of(self, mode: int) -> np.ndarray:
        """p_k = w_k v_k / (w . v) = d lambda / d a_kk of each state k in a mode (summing to
        one), from the mode's right and left eigenvectors."""
        if mode not in self._participation:
            right, left = self.vectors(mode)
            products = left * right
            self._participation[mode] = products / products.sum()
        return self._participation[mode]

    @property
    def status(self) -> Verdict:
        """stable, marginal or unstable, by the rightmost real part (``mgflow.dynamics.stability``)."""
        return verdict(self.max_real_part)

    @property
    def damping_ratio(self) -> FloatArray:
        magnitude = np.abs(self.eigenvalues)
        return np.where(magnitude > 0.0, -self.eigenvalues.real / np.where(magnitude > 0, magnitude, 1.0), 1.0)

    @property
    def frequency_hz(self) -> FloatArray:
        return np.asarray(np.abs(self.eigenvalues.imag) / (2.0 * np.pi), dtype=float)

    @property
    def max_real_part(self) -> float:
        return float(self.eigenvalues.real.max())

    def stable(self) -> bool:
        return self.status == "stable"

    def dominant(self, count: int) -> list[int]:
        """The ``count`` rightmost modes, one of each conjugate pair."""
        chosen = [k for k, lam in enumerate(self.eigenvalues) if lam.imag >= 0.0]
        return chosen[:count]

    def top_states(self, mode: int, count: int = 3) -> list[tuple[str, float]]:
        """The states with the largest participation magnitudes |p_ki| in a mode."""
        magnitude = np.abs(self.participation_of(mode))
        order = np.argsort(-magnitude)[:count]
        return [(self.state_names[i], float(magnitude[i])) for i in order]

    def table(self, count: int | None = None) -> KeyedTable:
        """The ``count`` rightmost modes (all by default), one of each pair, keyed by rank
        from 1, with the five states that take the largest part in each."""
        listed = self.dominant(len(self.eigenvalues) if count is None else count)
        rows = [
            {
                "mode": rank,
                "real": float(self.eigenvalues[k].real),
                "imag": float(abs(self.eigenvalues[k].imag)),
                "frequency_hz": float(self.frequency_hz[k]),
                "damping_ratio": float(self.damping_ratio[k]),
                "participation": dict(self.top_states(k, 5)),
            }
            for rank, k in enumerate(listed, start=1)
        ]
        return KeyedTable.from_rows(rows, key="mode")

    def tables(self) -> Mapping[str, KeyedTable]:
        return {"modes": self.table()}

    def to_dict(self, count: int | None = None) -> dict[str, Any]:
        """What ``mgflow modes --json`` prints: the ``count`` rightmost modes."""
        return {
            "case": self.case_name,
            "status": self.status,
            "stable": self.stable(),
            "max_real_part": self.max_real_part,
            "structural_zeros_removed": self.n_structural,
            "modes": self.table(count).records(),
            "timings_s": dict(self.timings_s),
        }


def why_unstable(modes: Modes, model: Model, shown: int = 3) -> str:
    """What an unstable verdict says: each growing mode (one of each pair, rightmost first)
    with its rate, the time it takes to grow by a factor e and its largest participations;
    and, for a mode at +-j omega* carried by the currents of lossless (r = 0) branches, what
    it is: a dc current circulating in their loop (a loop whose taps multiply to one keeps it
    as an invariant, removed before the verdict; otherwise it is a mode of its own, damped or
    driven only by what the loop's nodes connect, and any resistance in the loop damps it)."""
    growing = [k for k in modes.dominant(len(modes.eigenvalues)) if verdict(modes.eigenvalues[k].real) == "unstable"]
    described = [
        f"{lam.real:.4g} +- {abs(lam.imag):.4g}j 1/s ({abs(lam.imag) / (2 * math.pi):.3f} Hz, "
        f"{growth(lam.real)}) in {', '.join(f'{name} {share:.2f}' for name, share in modes.top_states(k))}"
        for k, lam in ((k, modes.eigenvalues[k]) for k in growing[:shown])
    ]
    more = f" and {len(growing) - shown} more" if len(growing) > shown else ""
    message = (
        f"the rightmost mode has a real part of {modes.max_real_part:.4g} 1/s; "
        f"{len(growing)} {'modes grow' if len(growing) != 1 else 'mode grows'}: {'; '.join(described)}{more}"
    )
    return message + "".join(_loop_current(modes, model, k) for k in growing[:1])


def _loop_current(modes: Modes, model: Model, mode: int) -> str:
    lam, branches = modes.eigenvalues[mode], model.net.branches
    omega = model.net.omega_nom_rad_s
    lossless = np.flatnonzero((branches.r_pu == 0.0) & (branches.x_pu > 0.0))
    carried = {name.removesuffix(".i.d").removesuffix(".i.q") for name, _ in modes.top_states(mode)}
    cycles = lossless_loops(branches.f[lossless], branches.t[lossless], np.ones(len(lossless)), model.net.n_node)
    supports = [[branches.ids[b] for b in lossless[np.abs(c) > 1e-9 * np.abs(c).max()]] for c in cycles]
    loop = next((ids for ids in supports if carried & set(ids)), None)
    if abs(abs(lam.imag) - omega) > 0.01 * omega or loop is None:
        return ""
    return (
        f". At +-j omega*, in the currents of the loop of lossless (r = 0) branches {', '.join(loop)}, it is a dc "
        "current circulating in the loop: not the loop's invariant flux (its taps do not multiply to one), it is "
        "damped or driven only by what the loop's nodes connect; a resistance in these branches damps it"
    )


def modes_at(model: Model, x: FloatArray, z: FloatArray, p: FloatArray) -> Modes:
    start = time.perf_counter()
    jacobian = model.jacobian_blocks(x, z, p)
    red = reduction(model)
    a_r = reduced_state_matrix(_eliminated(jacobian), red)
    vectors: Vectors
    if len(red.kept) <= DENSE_VECTORS_MAX_STATES:
        values, left, right = scipy.linalg.eig(a_r, left=True, right=True)  # type: ignore[misc]
        order = np.lexsort((-values.imag, -values.real))
        vectors = _DenseVectors(right[:, order], left.conj()[:, order])  # w = v_left^H, a row
    else:
        values = np.asarray(scipy.linalg.eigvals(a_r), dtype=complex)
        order = np.lexsort((-values.imag, -values.real))
        vectors = _SparseVectors(jacobian, red, values[order])
    return Modes(
        eigenvalues=values[order],
        vectors=vectors,
        state_names=[model.state_names[i] for i in red.kept],
        n_structural=model.n_x - len(red.kept),
        case_name=model.net.case.name,
        timings_s={"eigenvalues": time.perf_counter() - start},
    )


def rightmost_real_part(model: Model, x: FloatArray, z: FloatArray, p: FloatArray) -> float:
    """The spectral abscissa at (x, z, p): the eigenvalues alone, without the vectors that
    participation factors need."""
    a = state_matrix(model, x, z, p)
    red = reduction(model)
    return float(np.max(scipy.linalg.eigvals(reduced_state_matrix(a, red)).real))


def operating_point_modes(model: Model, p: FloatArray | None = None) -> Modes:
    """The modes at the power-flow solution of the model's case (with parameters p)."""
    from mgflow.dynamics.operating_point import accurate_power_flow, power_flow_point

    x, z = power_flow_point(model, accurate_power_flow(model.net.case))
    return modes_at(model, x, z, model.p_nominal if p is None else p)
