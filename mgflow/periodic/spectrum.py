"""Fourier coefficients of one period of a recorded waveform, integrated exactly: a state
as the piecewise-linear curve through its step ends, a bridge voltage as the piecewise
constant it is. The amplitude of order h is |(2/T) int_0^T y e^{-j h w t} dt| (peak p.u.,
the fundamental's comparable to the phasor of the power flow)."""

from __future__ import annotations

import numpy as np

from mgflow.network import FloatArray


def linear_amplitudes(t_s: FloatArray, y: FloatArray, period_s: float, orders: np.ndarray) -> np.ndarray:
    """Complex amplitudes of the piecewise-linear y(t) through (t_s, y), t_s spanning [0, T]."""
    w = 2.0 * np.pi * orders[:, None] / period_s  # (orders, 1)
    t0, t1 = t_s[:-1][None, :], t_s[1:][None, :]
    y0, y1 = y[:-1][None, :], y[1:][None, :]
    slope = (y1 - y0) / (t1 - t0)
    a = -1j * w
    # int y e^{a t} dt over a segment = [e^{a t} (y/a - slope/a^2)] from t0 to t1
    total = np.sum(np.exp(a * t1) * (y1 / a - slope / a**2) - np.exp(a * t0) * (y0 / a - slope / a**2), axis=1)
    return np.asarray(2.0 / period_s * total)


def constant_amplitudes(t_edges_s: FloatArray, levels: FloatArray, period_s: float, orders: np.ndarray) -> np.ndarray:
    """Complex amplitudes of the piecewise-constant signal at levels[i] on [t_i, t_i+1]."""
    w = 2.0 * np.pi * orders[:, None] / period_s
    a = -1j * w
    jumps = np.exp(a * t_edges_s[1:][None, :]) - np.exp(a * t_edges_s[:-1][None, :])
    return np.asarray(2.0 / period_s * np.sum(levels[None, :] * jumps / a, axis=1))


def thd_pct(amplitudes: np.ndarray) -> float:
    """Total harmonic distortion of amplitudes[0] = order 1, the rest orders 2, 3, ..."""
    return float(100.0 * np.sqrt(np.sum(np.abs(amplitudes[1:]) ** 2)) / np.abs(amplitudes[0]))
