"""``mgflow scan --harmonics``: the harmonic voltages the converters' switching makes at
every bus, in the frequency domain (the counterpart of ``mgflow pss``).

Each unit with a switched converter is a harmonic voltage source behind its filter
inductor (a Norton current V_h / z_L(h) at its capacitor node, z_L already in the passive
network): V_h its bridge's regular-sampled SPWM sideband (``devices.spwm_sideband_pu``) at
the modulation index its bridge voltage needs at the power flow's point (refused above 1,
by pss's rule), with phase n theta - m phi (theta the bridge voltage's angle, n = h - m m_f,
phi its carrier's phase: 2 pi carrier_phase_deg / 360, less m_f times the unit's angle in a
droop island, where each carrier is locked to its own unit's angle and the sidebands are at
h nu f*). The bus voltages are the network's
transfer impedances times these currents, superposed, each order at its sequence (its
baseband order n's: n = 1 mod 3 positive, 2 negative), which the power loads' admittance
law tells apart. What this leaves out, and ``mgflow pss`` keeps: the controllers' response
to the harmonics (the current loop sees them and modulates them back), the sampling's
baseband harmonics, the harmonics' effect on the fundamental; with the power loads as the
switched model carries them (``admittance``) those are a few per cent on pss_3dg and
pss_9dg (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgflow import devices, elements
from mgflow.case.model import Case
from mgflow.converters import check_modulation_index, read_bridges
from mgflow.errors import CaseError
from mgflow.network import FloatArray
from mgflow.scan.network import ScanNetwork, solved


@dataclass(frozen=True)
class HarmonicPrediction:
    buses: tuple[str, ...]
    orders: np.ndarray  # the sideband orders predicted
    amplitude_pu: FloatArray  # (orders, buses), p.u. of the phase peak
    fundamental_pu: FloatArray  # per bus, the power flow's

    @property
    def thd_pct(self) -> FloatArray:
        return np.asarray(100.0 * np.sqrt(np.sum(self.amplitude_pu**2, axis=0)) / self.fundamental_pu, dtype=float)


def predict_harmonics(case: Case, sn: ScanNetwork, nodes: np.ndarray) -> HarmonicPrediction:
    net = sn.net
    bridges = read_bridges(case, net)
    switched = [u for u, s in enumerate(bridges.switched) if s]
    if not switched:
        raise CaseError("--harmonics needs a unit with a switched converter (dgs[].converter)")
    pf = sn.power_flow
    state = pf.single_state()
    v = state.vm_pu * np.exp(1j * state.theta_rad)
    orders = np.array(sorted({h for _, h in devices.switching_bands(bridges.m_f)}))
    baseband = (orders - bridges.m_f * np.rint(orders / bridges.m_f)).astype(np.int64)  # n = h - m m_f
    # in a droop island every carrier is locked to its own unit's angle, so the sidebands
    # are at h nu f* and each carrier's phase is also m_f times its unit's angle
    locked = not net.frequency_fixed
    nu = orders * float(state.nu)
    position = sn.position
    filter_of = {int(node): k for k, node in enumerate(sn.filter_node)}
    currents = np.zeros((len(orders), len(sn.open_nodes)), dtype=complex)
    for u in switched:
        node = int(net.units.node[u])
        if node not in filter_of or position[node] < 0:
            raise CaseError(f"--harmonics: unit {net.units.ids[u]} has a converter but no filter")
        k = filter_of[node]
        row = pf.dgs[net.units.ids[u]]
        s_out = (row["p_kw"] + 1j * row["q_kvar"]) * 1e3 / net.s_base_va
        i_out = np.conj(s_out / v[node])
        i_l = i_out + 1j * sn.filter_b_pu[k] * v[node]
        bridge = v[node] + (sn.filter_r_pu[k] + 1j * sn.filter_x_pu[k]) * i_l
        m_index = check_modulation_index(case, bridges, u, abs(bridge))
        # the unit's frame is on its capacitor voltage (its voltage loop holds v_q = 0)
        own_angle = float(np.angle(v[node])) if locked else 0.0
        carrier_rad = 2.0 * np.pi * bridges.carrier_offset[u] - bridges.m_f * own_angle
        for j, h in enumerate(orders):
            source = devices.spwm_sideband_pu(
                int(h), bridges.m_f, m_index, bridges.half_dc_pu[u], float(np.angle(bridge)), carrier_rad
            )
            g, b = elements.series_admittance(sn.filter_r_pu[k], sn.filter_x_pu[k], nu[j])
            currents[j, position[node]] += source * (g + 1j * b)
    # each sideband's sequence is its baseband order n's (the carrier's phase is common to the legs)
    negative = baseband % 3 == 2
    voltages = solved(sn, nu, currents[:, :, None], negative)[:, :, 0]
    amplitude = np.zeros((len(orders), len(nodes)))
    for c, node in enumerate(nodes):
        if position[node] >= 0:
            amplitude[:, c] = np.abs(voltages[:, position[node]])
    return HarmonicPrediction(
        tuple(net.node_ids[int(n)] for n in nodes), orders, amplitude, np.asarray(state.vm_pu[nodes], dtype=float)
    )
