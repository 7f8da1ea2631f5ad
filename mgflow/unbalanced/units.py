"""Grid-forming units in phase coordinates: each acts on its node's positive-sequence voltage
by its kind's laws on its total three-phase power, and presents an admittance to the negative
and zero sequences.

A unit's three phase conductors carry V; its sequence voltages are V_k = W_k V (amplitude
invariant: a balanced set's V1 is its phase a). The unit injects

    I = B1 I1 + B2 I2 + B0 I0,    I2 = -y2 V2,  I0 = -y0 V0,

with I1 such that its total power is its laws' (``mgflow.kinds``, the balanced power flow's
P and Q laws, written once):

    3 (V1 conj(I1) + V2 conj(I2) + V0 conj(I0)) = S_law = S_base (P(x) + j Q(|V1|, u_v)),

so I1 = conj(S_law - S2 - S0) / (3 conj(V1)), S_k = -3 conj(y_k) |V_k|^2. A balanced network
has V2 = V0 = 0 and the balanced power flow's unit, P + jQ at |V| = |V1|.

The injection is not holomorphic in V (it reads |V1| and conj(V)), so its Jacobian is the
pair of Wirtinger derivatives dI/dV and dI/dconj(V), as the loads' (``newton.load_currents``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgflow.phase.transforms import FORTESCUE, FORTESCUE_INV

# V_k = W_k . V and the phase currents of a unit sequence current B_k (mgflow.phase.transforms)
W0, W1, W2 = FORTESCUE_INV
B0, B1, B2 = FORTESCUE.T


@dataclass(frozen=True)
class UnitCurrents:
    """Each unit's phase currents (m, 3), A, and their Wirtinger derivatives (m, 3, 3) with
    respect to its own three node voltages, and d I / d S_law (m, 3) per VA of P (the
    derivative per VA of Q is -j times it)."""

    current_a: np.ndarray
    di_dv: np.ndarray
    di_dvc: np.ndarray
    di_dp: np.ndarray


def sequence_voltage(v_abc: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(m,) sequence voltages of (m, 3) phase voltages."""
    result: np.ndarray = v_abc @ w
    return result


def unit_currents(
    v_abc: np.ndarray, s_law_va: np.ndarray, ds_dv1_va_per_v: np.ndarray, y2_s: np.ndarray, y0_s: np.ndarray
) -> UnitCurrents:
    """The units' injections at phase voltages ``v_abc`` (m, 3): ``s_law_va`` their laws' total
    power at this state, ``ds_dv1_va_per_v`` its derivative in |V1| (per volt), ``y2_s`` and
    ``y0_s`` their negative- and zero-sequence admittances."""
    v1, v2, v0 = (sequence_voltage(v_abc, w) for w in (W1, W2, W0))
    mag1 = np.abs(v1)
    s_seq = -3.0 * (np.conj(y2_s) * np.abs(v2) ** 2 + np.conj(y0_s) * np.abs(v0) ** 2)
    n = s_law_va - s_seq
    i1 = np.conj(n) / (3.0 * np.conj(v1))
    current = np.outer(i1, B1) - np.outer(y2_s * v2, B2) - np.outer(y0_s * v0, B0)
    # dN/dV and dN/dconj(V) per phase (m, 3): the law through |V1|, the sequences' powers
    ds1 = ds_dv1_va_per_v[:, None]
    dn_dv = ds1 * (np.conj(v1) / (2.0 * mag1))[:, None] * W1 + 3.0 * (
        (np.conj(y2_s) * np.conj(v2))[:, None] * W2 + (np.conj(y0_s) * np.conj(v0))[:, None] * W0
    )
    dn_dvc = ds1 * (v1 / (2.0 * mag1))[:, None] * np.conj(W1) + 3.0 * (
        (np.conj(y2_s) * v2)[:, None] * np.conj(W2) + (np.conj(y0_s) * v0)[:, None] * np.conj(W0)
    )
    scale = 1.0 / (3.0 * np.conj(v1))[:, None]
    di1_dv = np.conj(dn_dvc) * scale
    di1_dvc = np.conj(dn_dv) * scale - (i1 / np.conj(v1))[:, None] * np.conj(W1)
    linear = -(y2_s[:, None, None] * np.outer(B2, W2)[None] + y0_s[:, None, None] * np.outer(B0, W0)[None])
    di_dv = B1[None, :, None] * di1_dv[:, None, :] + linear
    di_dvc = B1[None, :, None] * di1_dvc[:, None, :]
    return UnitCurrents(current, di_dv, di_dvc, np.outer(scale[:, 0], B1))
