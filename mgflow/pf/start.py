"""Where the Newton iteration starts: flat, the case's own voltages, or DC angles.

``file`` takes the buses' ``v_start_pu`` / ``angle_start_deg`` (what a MATPOWER file
holds in VM, VA: MATPOWER's ``runpf`` starts there, and large cases converge from there
and diverge from flat), the flat values where they are absent. ``dc`` solves the DC
power flow B' theta = P for the angles, with |V| flat: the classic start for a case with
no stored voltages.
"""

from __future__ import annotations

import warnings
from typing import Final

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from mgflow import elements
from mgflow.errors import CaseError
from mgflow.network import accumulate
from mgflow.pf.formulation import Formulation, State

INITS: Final = ("file", "flat", "dc")


def start_state(form: Formulation, init: str) -> State:
    if init == "flat":
        return form.initial_state()
    if init == "file":
        return file_state(form)
    if init == "dc":
        return dc_state(form)
    raise CaseError(f"--init must be one of {', '.join(INITS)}, got {init!r}")


def file_state(form: Formulation) -> State:
    """The flat start with every given start value of the case put in."""
    state = form.initial_state()
    net = form.net
    roles = net.roles
    v = ~np.isnan(net.start_v_pu) & ~roles.fixed_v
    state.vm_pu[v] = net.start_v_pu[v]
    angle = ~np.isnan(net.start_angle_rad) & roles.free_angle
    state.theta_rad[angle] = net.start_angle_rad[angle]
    return state


def dc_state(form: Formulation) -> State:
    """Angles of the DC power flow (lossless branches of reactance x / tap, loads at 1 p.u.,
    phase shifts as injections); the units share what the sources do not give by their
    droop gains, and the frequency follows from their droop."""
    state = form.initial_state()
    net = form.net
    roles = net.roles
    n = net.n_node
    br = net.branches
    ratio = np.abs(br.tap)
    b = 1.0 / (br.x_pu * ratio)
    shift = np.angle(br.tap)
    rows = np.concatenate([br.f, br.t, br.f, br.t])
    cols = np.concatenate([br.f, br.t, br.t, br.f])
    values = np.concatenate([b, b, -b, -b])
    matrix = sp.csc_array((values, (rows, cols)), shape=(n, n))
    # A phase shifter's flow b (theta_f - theta_t - shift) moves b * shift to the
    # injections: into its from end, out of its to end (MATPOWER's makeBdc).
    p = accumulate(br.f, (b * shift).astype(complex), n).real - accumulate(br.t, (b * shift).astype(complex), n).real
    p += form.fixed_injection_pu.real
    pl, il = net.power_loads, net.impedance_loads
    p -= accumulate(pl.node, pl.p_pu.astype(complex), n).real
    g_load, _ = elements.series_admittance(il.r_pu, il.x_pu, 1.0)
    p -= accumulate(il.node, g_load.astype(complex), n).real
    p -= net.g_shunt_pu
    units = net.units
    fixed_angle = roles.slack.copy()
    if not fixed_angle.any():
        # No slack: the units cover the imbalance as their droop shares it.
        share = form.g_f / form.g_f.sum() if len(units.ids) and form.g_f.sum() > 0 else np.zeros(len(units.ids))
        imbalance = p.sum() + units.p_set_pu.sum()
        p_units = units.p_set_pu - share * imbalance
        p += accumulate(units.node, p_units.astype(complex), n).real
        reference = roles.reference if roles.reference is not None else 0
        fixed_angle[reference] = True
        with np.errstate(divide="ignore", invalid="ignore"):
            nu = 1.0 - (p_units - units.p_set_pu) / form.g_f
        if form.layout.has_nu and np.isfinite(nu).any():
            state.nu = float(np.nanmean(nu))
    free = np.flatnonzero(~fixed_angle)
    fixed = np.flatnonzero(fixed_angle)
    theta = state.theta_rad.copy()
    if len(free):
        reduced = matrix[free][:, free].tocsc()
        rhs = p[free] - matrix[free][:, fixed] @ theta[fixed]
        # A singular B' (a part joined by zero reactances only) leaves the flat angles.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", spla.MatrixRankWarning)
            try:
                solved = spla.spsolve(reduced, rhs)
            except RuntimeError:
                solved = np.full(len(free), np.nan)
        if np.all(np.isfinite(solved)):
            theta[free] = solved
    state.theta_rad[roles.free_angle] = theta[roles.free_angle]
    return state
