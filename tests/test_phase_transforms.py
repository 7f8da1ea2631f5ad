"""Shared phase helpers against closed forms: Fortescue, VUF, sequence matrices, Kron reduction."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mgflow.phase import (
    delta_stamp,
    fortescue,
    inverse_fortescue,
    kron_reduce,
    kron_reduce_dfreq,
    sequence_impedances,
    symmetric_from_sequence,
    vuf,
)

finite = st.floats(-10.0, 10.0, allow_nan=False)
cplx = st.builds(complex, finite, finite)
A = np.exp(2j * np.pi / 3)


@given(cplx, cplx, cplx)
def test_fortescue_splits_phase_voltages_into_their_sequence_components(v0, v1, v2):
    # Va = V0 + V1 + V2, Vb = V0 + a^2 V1 + a V2, Vc = V0 + a V1 + a^2 V2: the textbook synthesis
    v_abc = np.array([v0 + v1 + v2, v0 + A**2 * v1 + A * v2, v0 + A * v1 + A**2 * v2])
    assert np.allclose(fortescue(v_abc), [v0, v1, v2], atol=1e-12)
    assert np.allclose(inverse_fortescue(fortescue(v_abc)), v_abc, atol=1e-12)


def test_vuf_is_the_negative_over_the_positive_sequence_magnitude():
    balanced = 230.0 * np.exp(-2j * np.pi / 3 * np.arange(3))
    assert vuf(balanced) < 1e-15
    # 2 % negative sequence on top of a positive one
    negative = 0.02 * 230.0 * np.exp(+2j * np.pi / 3 * np.arange(3) + 0.7j)
    assert abs(vuf(balanced + negative) - 0.02) < 1e-14
    assert np.isnan(vuf(np.ones(3)))  # zero sequence alone: no V1


@given(cplx, cplx)
def test_sequence_diagonalisation_of_the_phase_matrix_gives_back_z1_z0(z1, z0):
    z_seq = sequence_impedances(symmetric_from_sequence(z1, z0, 3))
    scale = 1.0 + abs(z1) + abs(z0)
    assert np.allclose(z_seq, np.diag([z0, z1, z1]), atol=1e-12 * scale)


def test_single_phase_sequence_matrix_is_z1():
    assert symmetric_from_sequence(1 + 2j, 5 + 7j, 1).tolist() == [[1 + 2j]]


def _random_y(rng, n):
    m = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    return m @ m.T + n * np.eye(n)  # complex symmetric, as a passive network's Y is


@settings(max_examples=30)
@given(st.integers(0, 2**32 - 1), st.integers(2, 6), st.data())
def test_kron_reduction_equals_eliminating_nodes_from_the_node_equations(seed, n, data):
    rng = np.random.default_rng(seed)
    y = _random_y(rng, n)
    keep = sorted(data.draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=n - 1)))
    drop = [k for k in range(n) if k not in keep]
    v_keep = rng.normal(size=len(keep)) + 1j * rng.normal(size=len(keep))
    # Solve the full equations Y V = I with no injection at the dropped nodes, the kept voltages given
    v_drop = np.linalg.solve(y[np.ix_(drop, drop)], -y[np.ix_(drop, keep)] @ v_keep)
    v = np.zeros(n, dtype=complex)
    v[keep], v[drop] = v_keep, v_drop
    i_full = (y @ v)[keep]
    assert np.allclose(kron_reduce(y, keep) @ v_keep, i_full, rtol=1e-10, atol=1e-10 * np.abs(i_full).max())


def test_kron_reduction_derivative_against_a_central_difference():
    rng = np.random.default_rng(3)
    y0, y1 = _random_y(rng, 5), _random_y(rng, 5)

    def m(t):
        return y0 + t * y1 + t * t * 0.3 * y1.T @ y0

    def dm(t):
        return y1 + 2.0 * t * 0.3 * y1.T @ y0

    keep = [0, 2, 4]
    h = 1e-5
    fd = (kron_reduce(m(0.4 + h), keep) - kron_reduce(m(0.4 - h), keep)) / (2 * h)
    exact = kron_reduce_dfreq(m(0.4), dm(0.4), keep)
    assert np.linalg.norm(exact - fd) / np.linalg.norm(exact) < 1e-8


def test_delta_stamp_connects_each_unit_line_to_line():
    y = 2.0 - 1.0j
    three = delta_stamp(y, 3)
    v = np.array([1.0, 0.3 + 0.2j, -0.5j])
    # unit i from i to i+1: its current y (Vi - Vi+1) leaves node i and enters node i+1
    branch = [y * (v[i] - v[(i + 1) % 3]) for i in range(3)]
    assert np.allclose(three @ v, [branch[0] - branch[2], branch[1] - branch[0], branch[2] - branch[1]])
    open_delta = delta_stamp(y, 2)  # a-b and b-c, three conductors
    assert open_delta.shape == (3, 3) and open_delta[0, 2] == 0
    assert delta_stamp(y, 1).tolist() == [[y, -y], [-y, y]]
