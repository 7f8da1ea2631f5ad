"""A grid-forming unit's sequence impedance (``mgflow.kinds.sequence_impedance``) against the
averaged model it is written from: the closed-loop scan of the whole linearised model, with
the network's part removed in closed form, and a time-domain integration with a
negative-sequence current injected, read in phase coordinates."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
from hypothesis import given, settings
from hypothesis import strategies as st

import mgflow
from mgflow.dynamics.events import Event
from mgflow.dynamics.parameters import compile_dynamics
from mgflow.dynamics.simulate import simulate
from mgflow.kinds.sequence_impedance import sequence_admittances, unit_admittance_pu
from mgflow.network import compile_network
from mgflow.scan.closed_loop import closed_loop

F_HZ, V_KV, S_KVA = 50.0, 0.4, 10.0
Z_BASE_OHM = V_KV**2 / (S_KVA * 1e-3)
LINE = {"r_ohm": 0.3, "l_mh": 1.0, "c_uf": 40.0}
LOAD = {"r_ohm": 50.0, "l_mh": 30.0}
# Gains other than the schema's defaults, a partial feed-forward among them, so that every
# term of the formula counts; the inner loops' slowest mode at -182 1/s, so that the time
# domain settles in 0.2 s.
GAINS = {"kpc": 10.0, "kic": 5000.0, "kpv": 0.05, "kiv": 40.0, "kff": 0.75}
FILTER = {"r_ohm": 0.1, "l_mh": 1.25, "c_uf": 27.0}
HELD_HZ = 1e-8  # a power filter that holds the outer loops' references (the model's assumption)


def _island(
    power_filter_hz: float,
    control: str = "droop",
    secondary: dict | None = None,
    kp_rad_s_w: float = 1.25e-5,
    gains: dict | None = None,
    filter_: dict | None = None,
) -> mgflow.Case:
    """One unit at B1 (its filter capacitor there, beside the line's charging), a pi line to
    B2 and an RL load there."""
    data = {
        "mgflow": 1,
        "name": "one-unit",
        "base": {"s_kva": S_KVA, "v_kv": V_KV, "f_hz": F_HZ},
        "buses": [{"id": "B1"}, {"id": "B2"}],
        "lines": [{"id": "L", "from": "B1", "to": "B2", **LINE}],
        "loads": [{"id": "LD", "bus": "B2", **LOAD}],
        "dgs": [
            {
                "id": "DG1",
                "bus": "B1",
                "control": control,
                "kp": kp_rad_s_w,
                "kq": 1.0e-3,
                "v_set_pu": 1.0,
                "filter": filter_ or FILTER,
                "power_filter_hz": power_filter_hz,
                "gains": gains or GAINS,
            }
        ],
    }
    if secondary is not None:
        data["secondary"] = secondary
    return mgflow.Case.from_dict(data)


def _network_admittance_pu(f_hz: np.ndarray) -> np.ndarray:
    """What B1 sees of the network at signed frequency f as a space vector: half the line's
    charging, then its series RL to B2, the other half and the load (each element's phasor
    law at omega = 2 pi f, negative for a negative-sequence space vector)."""
    w = 2.0 * math.pi * np.asarray(f_hz, dtype=float)
    shunt = 1j * w * 0.5 * LINE["c_uf"] * 1e-6 * Z_BASE_OHM
    load = Z_BASE_OHM / (LOAD["r_ohm"] + 1j * w * LOAD["l_mh"] * 1e-3)
    series = (LINE["r_ohm"] + 1j * w * LINE["l_mh"] * 1e-3) / Z_BASE_OHM
    return shunt + 1.0 / (series + 1.0 / (shunt + load))


def _formula_and_scan(case: mgflow.Case, multiples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Z at B1 (p.u.) at multiples of the island's frequency: the unit's formula in parallel
    with the network's closed form, and the scan of the whole closed loop."""
    net = compile_network(case)
    nu = mgflow.solve(case).frequency_hz / F_HZ
    f = multiples * nu * F_HZ
    # the node's charging beyond the filter, written here from the line's data
    b_other = np.array([2.0 * math.pi * F_HZ * 0.5 * LINE["c_uf"] * 1e-6 * Z_BASE_OHM])
    unit = unit_admittance_pu(compile_dynamics(net).units, f, F_HZ, nu, b_other)[:, 0]
    loop = closed_loop(case, ("B1",))
    scanned = loop.impedances_pu(f, np.array([0]), np.array([0]))[:, 0]
    return 1.0 / (unit + _network_admittance_pu(f)), scanned


# The negative sequence at the fundamental and at 3 f1; the positive at 2 f1, 3 f1 and 20 f1
# (at f1 itself the integrators make the unit's Z zero: there the droop laws hold it).
MULTIPLES = np.array([-1.0, -3.0, 2.0, 3.0, 20.0])


def test_a_droop_units_impedance_is_the_closed_loop_scans_with_its_references_held():
    """Measured 7e-12 at -f1, 2.4e-11 at worst (+2 f1): the filter at 1e-8 Hz passes 1e-10 of
    the P and Q ripple."""
    formula, scanned = _formula_and_scan(_island(HELD_HZ), MULTIPLES)
    np.testing.assert_allclose(formula, scanned, rtol=1e-9)


@settings(max_examples=12)
@given(
    kpc=st.floats(0.5, 50.0),
    kic=st.floats(1.0, 1e4),
    kpv=st.floats(1e-3, 0.5),
    kiv=st.floats(0.1, 200.0),
    kff=st.floats(0.0, 1.0).map(lambda k: round(k, 6)),
    r_ohm=st.sampled_from([0.0, 0.01, 0.1, 1.0]),
    l_mh=st.floats(0.2, 10.0),
    c_uf=st.floats(2.0, 200.0),
)
def test_the_formula_holds_for_any_gains_and_filter(kpc, kic, kpv, kiv, kff, r_ohm, l_mh, c_uf):
    """The same truth over the gains' and the filter's ranges (stable or not: the scan's
    linear response is defined either way); measured 3.7e-10 at worst over 30 draws."""
    gains = {"kpc": kpc, "kic": kic, "kpv": kpv, "kiv": kiv, "kff": kff}
    filter_ = {"r_ohm": r_ohm, "l_mh": l_mh, "c_uf": c_uf}
    formula, scanned = _formula_and_scan(_island(HELD_HZ, gains=gains, filter_=filter_), MULTIPLES)
    np.testing.assert_allclose(formula, scanned, rtol=1e-8)


def test_the_held_references_error_is_first_order_in_the_power_filters_cut_off():
    """The model drops the droop's response to the double-frequency ripple of P and Q, which
    the first-order filter passes at omega_c / |j 2 omega_1 + omega_c|: the difference from
    the full closed loop is 3.7e-3 of |Z| at -f1 at the schema's 5 Hz in this island
    (measured), and ten times the cut-off makes it ten times larger."""
    errors = []
    for cut_off_hz in (0.05, 0.5, 5.0):
        formula, scanned = _formula_and_scan(_island(cut_off_hz), np.array([-1.0]))
        errors.append(abs(formula[0] - scanned[0]) / abs(scanned[0]))
    ratios = np.array(errors[1:]) / np.array(errors[:-1])
    gain = np.array([abs(h / (2j * 2 * math.pi * F_HZ + h)) for h in 2 * math.pi * np.array([0.05, 0.5, 5.0])])
    np.testing.assert_allclose(ratios, gain[1:] / gain[:-1], rtol=0.02)
    assert 1e-3 < errors[-1] < 1e-2


def test_a_hierarchical_unit_has_the_same_inner_loops():
    """The kind changes the outer control only. The secondary's voltage restoration acts on
    the bus's unfiltered magnitude, so its gains pass the double-frequency ripple; with them
    small (voltage kp 0, ki 1e-6 1/s; frequency ki 4e-6 1/s with the unit's kp scaled as
    much, so that its P law's gain stays; mgflow's default frequency kp is 0) the unit is
    the formula's (measured 3.7e-9 at worst, what the integrators left pass)."""
    secondary = {
        "frequency": {"bus": "B2", "ki": 4e-6},
        "voltage": [{"bus": "B2", "v_ref_pu": 1.0, "kp": 0.0, "ki": 1e-6, "dgs": ["DG1"]}],
    }
    formula, scanned = _formula_and_scan(_island(HELD_HZ, "hierarchical", secondary, 1.25e-11), MULTIPLES)
    np.testing.assert_allclose(formula, scanned, rtol=2e-8)


def test_the_voltage_restorations_proportional_gain_is_what_the_static_model_leaves_out():
    """The restoration's kp acts on the restored bus's magnitude unfiltered: a
    negative-sequence V2 there ripples |V| at 2 f1 by |V2|, the reference by kp |V2|, and the
    unit's voltage with it, so the static model's error is linear in kp (6.8e-2 of |Z| at -f1
    with the thesis's kp 0.2 in this island, measured; the thesis's other secondary gains,
    kp_w 0.02, ki_w 4, ki_v 4, add 1.4e-3, 4.6e-4 and 2.2e-3 each)."""
    errors = []
    for kp in (0.02, 0.2):
        secondary = {
            "frequency": {"bus": "B2", "ki": 4e-6},
            "voltage": [{"bus": "B2", "v_ref_pu": 1.0, "kp": kp, "ki": 1e-6, "dgs": ["DG1"]}],
        }
        formula, scanned = _formula_and_scan(_island(HELD_HZ, "hierarchical", secondary, 1.25e-11), np.array([-1.0]))
        errors.append(abs(formula[0] - scanned[0]) / abs(scanned[0]))
    assert errors[1] / errors[0] == pytest.approx(10.0, rel=0.05)
    assert 0.03 < errors[1] < 0.15


def _phasors(t: np.ndarray, signal: np.ndarray, f_hz: float) -> complex:
    """The phasor X of Re(X e^{j 2 pi f t}) in a real signal, fitted by least squares beside
    its third harmonic (the mirror of a negative-sequence source) and a constant."""
    w = 2.0 * math.pi * f_hz
    basis = np.column_stack([np.cos(w * t), np.sin(w * t), np.cos(3 * w * t), np.sin(3 * w * t), np.ones_like(t)])
    c = np.linalg.lstsq(basis, signal, rcond=None)[0]
    return complex(c[0], -c[1])


def test_the_negative_sequence_admittance_is_the_time_domains_in_phase_coordinates():
    """A 1e-3 p.u. negative-sequence current into B1 in ``mgflow simulate``: the three phase
    waveforms rebuilt from the space vectors, their phasors at f1 fitted over the last 0.1 s,
    and V2, I2 by symmetrical components. The unit's y2 is the probe's I2 / V2 less the
    network's sequence admittance (a passive network's at +f1), in siemens. Measured
    agreement 1.3e-9 (the inner loops are linear, the outer ones held; what is left is the
    integrator's tolerance)."""
    case = _island(HELD_HZ)
    net = compile_network(case)
    nu = mgflow.solve(case).frequency_hz / F_HZ
    f1 = nu * F_HZ
    t_end = 0.3
    sim = simulate(case, t_end, events=[Event(0.0, "inject", "B1", {"i_pu": 1e-3, "f_hz": -f1})], dt_out_s=2e-5)
    t = sim.time_s
    theta = scipy.integrate.cumulative_trapezoid(net.omega_nom_rad_s * sim.column("DG1.nu"), t, initial=0.0)
    turn = np.exp(1j * theta)  # the frame turns with the unit
    v = (sim.column("B1.v_d") + 1j * sim.column("B1.v_q")) * turn
    i = (sim.column("B1.inj_d") + 1j * sim.column("B1.inj_q")) * turn
    a = np.exp(2j * math.pi / 3)
    last = t >= t_end - 0.1

    def negative(space_vector: np.ndarray) -> complex:
        phases = [_phasors(t[last], np.real(space_vector[last] * k), f1) for k in (1.0, a * a, a)]
        return (phases[0] + a * a * phases[1] + a * phases[2]) / 3.0

    v2, i2 = negative(v), negative(i)
    # I2 into the node = (y2 unit + y2 network) V2
    measured_s = (i2 / v2 - _network_admittance_pu(np.array([f1]))[0]) / Z_BASE_OHM
    (y2_s,) = sequence_admittances(net, compile_dynamics(net).units, nu).y2_s
    assert y2_s == pytest.approx(measured_s, rel=1e-7)
