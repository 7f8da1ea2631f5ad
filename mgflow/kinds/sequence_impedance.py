"""What a grid-forming unit presents to currents other than its positive-sequence
fundamental: the closed-loop output impedance of its averaged model's inner loops.

Every unit kind shares one inverter (``mgflow.dynamics.builder._units``; Pogaku et al. 2007):
in its dq frame, turning at omega_u = nu omega*, with the node voltage v (its filter
capacitor's), the output current i_o it measures (what leaves the node into the network's
branches, loads and shunts; the node's capacitors are not in it), the inductor current i_l,

    i_l* = kff i_o + j b_f v + Gv(s) (v_ref - v),    Gv = kpv + kiv / s,
    v_inv = j x_f i_l + Gc(s) (i_l* - i_l),          Gc = kpc + kic / s,
    (x_f / omega*) (d/dt + j omega_u) i_l = v_inv - v - r_f i_l,
    (b / omega*) (d/dt + j omega_u) v = i_l - i_o,   b = b_f + b_other,

all in p.u. of the node's impedance base with time in seconds; b_other is the node's
capacitance beyond the filter's (line charging, capacitor banks). The decoupling terms are
written at omega*, the inductor and capacitor turn at omega_u. With the unit's references
held (v_ref, its angle and frequency: its kind's outer control), a space vector at signed
stationary frequency omega = 2 pi f appears in the frame at s = j (omega - omega_u), and
eliminating i_l gives Z = -v / i_o:

    Z = (Zl + Gc (1 - kff)) / (1 + Yc Zl + Gc (Gv + j (b omega / omega* - b_f))),
    Zl = r_f + j x_f (omega / omega* - 1),    Yc = j b omega / omega*.

The unit as the network sees it, the network's capacitors at the node on the network's side,
is the admittance 1 / Z - j b_other omega / omega*. At the positive-sequence fundamental
(s = 0) the integrators make Z = 0: there the kind's laws (the power flow's) hold the unit,
not this impedance. At the negative-sequence fundamental (omega = -omega_u) the frame sees
s = -2 j omega_u.

What it leaves out: the outer control. A negative-sequence current makes the measured P and
Q ripple at 2 omega_u; their first-order filter (cut-off omega_c) passes
omega_c / |j 2 omega_u + omega_c| of it, which the droop slopes turn into a ripple of the
reference voltage and angle (a negative-sequence term at omega and a positive-sequence
third harmonic). The static model takes the filtered P and Q as their averages (the power
flow's), so that term is dropped: an error first order in omega_c / (2 omega_u) times the
droop slopes. A hierarchical unit's secondary control is dropped the same way, though its
voltage restoration reads the restored bus's magnitude unfiltered, so that its proportional
gain kp passes that bus's ripple (by |V2|) whole: an error linear in kp, of another bus's
V2, which no admittance of the unit's own can carry. tests/test_unit_sequence_impedance.py
measures both against the full closed loop of ``mgflow.scan.closed_loop``. The zero
sequence is open: a three-leg bridge gives its current no path (a grounded-wye winding or a
four-leg bridge is not modelled yet).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Not imported by mgflow.kinds itself, which mgflow.dynamics.parameters imports: no cycle.
from mgflow.dynamics.parameters import UnitDynamics, node_capacitance_pu, unit_z_base_ohm
from mgflow.network import ComplexArray, FloatArray, Network


def output_impedance_pu(
    loops: UnitDynamics,
    f_hz: FloatArray,
    f_nom_hz: float,
    nu: float = 1.0,
    b_other_pu: FloatArray | None = None,
) -> ComplexArray:
    """(frequencies, units): Z = -dv/di_o at each unit's node, p.u. of its node's base, as
    space vectors at signed stationary frequencies ``f_hz`` (negative: negative sequence; the
    convention of ``ClosedLoop.impedances_pu``), the frame turning at ``nu`` f*, references
    held. ``b_other_pu``: per unit, the node's capacitance at f* beyond the filter's (0 where
    None)."""
    w = np.asarray(f_hz, dtype=float)[:, None] / f_nom_hz  # omega / omega*
    s = 1j * 2.0 * math.pi * f_nom_hz * (w - nu)  # the frame's view, rad/s
    b_f = loops.b_f_pu[None, :]
    b = b_f + (0.0 if b_other_pu is None else np.asarray(b_other_pu, dtype=float)[None, :])
    with np.errstate(divide="ignore", invalid="ignore"):
        g_v = loops.kpv_pu + loops.kiv_pu_s / s
        g_c = loops.kpc_pu + loops.kic_pu_s / s
    z_l = loops.r_f_pu + 1j * loops.x_f_pu * (w - 1.0)
    y_c = 1j * b * w
    numerator = z_l + g_c * (1.0 - loops.kff)
    denominator = 1.0 + y_c * z_l + g_c * (g_v + 1j * (b * w - b_f))
    # s = 0 (the positive-sequence fundamental): the integrators hold v, Z is 0 exactly.
    z = np.where(s == 0.0, 0.0, numerator / np.where(s == 0.0, 1.0, denominator))
    return np.asarray(z, dtype=complex)


def unit_admittance_pu(
    loops: UnitDynamics,
    f_hz: FloatArray,
    f_nom_hz: float,
    nu: float = 1.0,
    b_other_pu: FloatArray | None = None,
) -> ComplexArray:
    """(frequencies, units): the space-vector admittance the unit presents to the network,
    i_o + i_other = -Y v (the node's other capacitors, b_other, counted as the network's)."""
    z = output_impedance_pu(loops, f_hz, f_nom_hz, nu, b_other_pu)
    other = 0.0 if b_other_pu is None else np.asarray(b_other_pu, dtype=float)[None, :]
    w = np.asarray(f_hz, dtype=float)[:, None] / f_nom_hz
    return np.asarray(1.0 / z - 1j * other * w, dtype=complex)


@dataclass(frozen=True)
class SequenceAdmittances:
    """Per unit (network order), siemens per phase (wye equivalent) at the negative- and
    zero-sequence fundamental, as sequence phasors: I2 = -y2 V2, I0 = -y0 V0, the currents
    the unit injects into the network."""

    y2_s: ComplexArray
    y0_s: ComplexArray


def sequence_admittances(net: Network, loops: UnitDynamics, nu: float = 1.0) -> SequenceAdmittances:
    """Each unit's y2 at -nu f* from its inner loops (``unit_admittance_pu``; ``loops`` is
    ``compile_dynamics(net).units``), its node's other capacitors left to the network as the
    time-domain model has them, and y0 (open: a three-leg bridge). The sequence phasor of a
    negative-sequence set is the conjugate of its space vector's coefficient at -omega, so
    y2 = conj(Y(-nu f*))."""
    f_nom_hz = net.omega_nom_rad_s / (2.0 * math.pi)
    b_other = node_capacitance_pu(net)[net.units.node]
    y_pu = unit_admittance_pu(loops, np.array([-nu * f_nom_hz]), f_nom_hz, nu, b_other)[0]
    z_base_ohm = unit_z_base_ohm(net)
    y2 = np.conj(y_pu) / z_base_ohm
    return SequenceAdmittances(np.asarray(y2, dtype=complex), np.zeros(len(y2), dtype=complex))
