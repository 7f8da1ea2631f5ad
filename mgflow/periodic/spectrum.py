"""Fourier coefficients of one period of a recorded waveform, integrated exactly: a state
as the piecewise-linear curve through its step ends, a bridge voltage as the piecewise
constant it is. The amplitude of order h is |(2/T) int_0^T y e^{-j h w t} dt| (peak p.u.,
the fundamental's comparable to the phasor of the power flow)."""

from __future__ import annotations

import numpy as np

from mgflow.network import FloatArray


def linear_amplitudes(t_s: FloatArray, y: FloatArray, period_s: float, orders: np.ndarray) -> np.ndarray:
    """Complex amplitudes of the piecewise-linear y(t) through (t_s, y), t_s spanning [0, T];
    y one signal or one per row (the weights of each sample, shared by the rows, are formed
    once, a few orders at a time)."""
    rows = np.atleast_2d(y)
    out = np.empty((rows.shape[0], len(orders)), dtype=complex)
    dt = np.diff(t_s)
    for first in range(0, len(orders), ORDERS_AT_A_TIME):
        block = orders[first : first + ORDERS_AT_A_TIME]
        a = -1j * 2.0 * np.pi * block[:, None] / period_s  # (orders, 1)
        e = np.exp(a * t_s[None, :])
        # int over a segment of y e^{a t} = y0 w0 + y1 w1, exactly for y linear on it; a
        # segment of no length (two cuts at one instant) takes its limit, where w0 = w1 = 0
        empty = dt == 0.0
        chord = np.where(
            empty[None, :], e[:, :-1] / a, (e[:, 1:] - e[:, :-1]) / (a * a * np.where(empty, 1.0, dt)[None, :])
        )
        weights = np.zeros_like(e)
        weights[:, :-1] += -e[:, :-1] / a + chord
        weights[:, 1:] += e[:, 1:] / a - chord
        out[:, first : first + len(block)] = rows @ weights.T
    amplitudes = 2.0 / period_s * out
    return amplitudes[0] if np.ndim(y) == 1 else amplitudes


ORDERS_AT_A_TIME = 32


def constant_amplitudes(t_edges_s: FloatArray, levels: FloatArray, period_s: float, orders: np.ndarray) -> np.ndarray:
    """Complex amplitudes of the piecewise-constant signal at levels[i] on [t_i, t_i+1]."""
    w = 2.0 * np.pi * orders[:, None] / period_s
    a = -1j * w
    jumps = np.exp(a * t_edges_s[1:][None, :]) - np.exp(a * t_edges_s[:-1][None, :])
    return np.asarray(2.0 / period_s * np.sum(levels[None, :] * jumps / a, axis=1))


def thd_pct(amplitudes: np.ndarray) -> float:
    """Total harmonic distortion of amplitudes[0] = order 1, the rest orders 2, 3, ..."""
    return float(100.0 * np.sqrt(np.sum(np.abs(amplitudes[1:]) ** 2)) / np.abs(amplitudes[0]))
