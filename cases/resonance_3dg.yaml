# The thesis's chapter-1 Case I (section 1.2.1.1, Table 1.2, after its reference [24]): an
# islanded microgrid of three droop-controlled converters with LCL filters, joined by
# pi-section lines, with two RL loads; m_f = 39. The thesis finds the averaged model
# stable and the switched one unstable, through a parallel resonance near 2160 Hz at N1
# excited by the m_f +- 2 harmonics (Fig. 1.13-1.14).
# Where the numbers come from, Table 1.2: inverter-side filter inductors 12.7 mH (DG1,
# DG3) and 1.27 mH (DG2), grid-side inductors 1.48 mH (the feeders here), filter
# capacitors 3.97 uF (DG1, DG3) and 21.5 uF (DG2); lines 0.208 ohm, 0.212 mH, 3.31 uF;
# loads 1.92 ohm and 0.214 H; m_f = 39.
# mgflow's choices (Fig. 1.12 and the controls are not in the thesis): 60 Hz (there the
# 37th sideband, 2220 Hz, sits next to the LCL resonance of DG1 and DG3, 2194 Hz, and to
# the thesis's 2160 Hz; at 50 Hz the m_f +- 2 sidebands are at 1850 and 2050 Hz), 480 V,
# the chain N1 - N2 - N3 with a unit at each node and the loads at N1 and N3 (R and L in
# series: a parallel 1.92 ohm would be 120 kW, more than the 12.7 mH filters can pass),
# 0.1 ohm in the filter inductors and 0.05 ohm in the feeders, 5 kVA units, droops
# kp = 5e-5 rad/s/W and kq = 5e-4 V/var (larger droops make the averaged model unstable),
# the dq voltage and current loops of mgflow's averaged model with kpc = 3.5 V/A (DG1, DG3)
# and 1.5 V/A (DG2), kpv = 0.05 A/V, Table 4.1's kic and kiv, and v_dc = 900 V.
# What mgflow finds (mgflow modes, mgflow pss): the averaged model is stable (rightmost
# eigenvalue -4.07 1/s; the LCL resonance of DG1 and DG3 is a mode near 2.1 kHz damped at
# -208 1/s); the switched model converges quadratically (8 iterations from the power
# flow) to an orbit that is UNSTABLE, max |mu| = 65.8 (carriers locked to their units'
# angles; 63.8 with every carrier on DG1's). Its unstable Floquet mode (the
# eigenvector propagated over a period and Fourier-analysed, by hand) is DG2's
# filter current at 835 Hz with its carrier image at 1505 Hz (2340 - 835): DG2's current
# loop sampled at 2340 Hz, not the 2160 Hz resonance. The resonance shows in the
# harmonics: the 37th and 41st orders at N1 are 3.5 % and 4.1 %, above DG1's capacitor
# node (1.6 %, 1.5 %).
mgflow: 1
name: resonance-3dg
base: {s_kva: 10, v_kv: 0.48, f_hz: 60}

buses:
  - {id: N1}
  - {id: N2}
  - {id: N3}

lines:
  - {id: L12, from: N1, to: N2, r_ohm: 0.208, l_mh: 0.212, c_uf: 3.31}
  - {id: L23, from: N2, to: N3, r_ohm: 0.208, l_mh: 0.212, c_uf: 3.31}

loads:
  - {id: LD1, bus: N1, r_ohm: 1.92, l_mh: 214}
  - {id: LD2, bus: N3, r_ohm: 1.92, l_mh: 214}

dgs:
  - id: DG1
    bus: N1
    control: droop
    kp: 5.0e-5
    kq: 5.0e-4
    s_max_kva: 5
    filter: {r_ohm: 0.1, l_mh: 12.7, c_uf: 3.97}
    feeder: {r_ohm: 0.05, l_mh: 1.48}
    gains: {kpc: 3.5, kic: 40.0, kpv: 0.05, kiv: 4.5}
    converter: {v_dc_v: 900, m_f: 39}
  - id: DG2
    bus: N2
    control: droop
    kp: 5.0e-5
    kq: 5.0e-4
    s_max_kva: 5
    filter: {r_ohm: 0.1, l_mh: 1.27, c_uf: 21.5}
    feeder: {r_ohm: 0.05, l_mh: 1.48}
    gains: {kpc: 1.5, kic: 40.0, kpv: 0.05, kiv: 4.5}
    converter: {v_dc_v: 900, m_f: 39}
  - id: DG3
    bus: N3
    control: droop
    kp: 5.0e-5
    kq: 5.0e-4
    s_max_kva: 5
    filter: {r_ohm: 0.1, l_mh: 12.7, c_uf: 3.97}
    feeder: {r_ohm: 0.05, l_mh: 1.48}
    gains: {kpc: 3.5, kic: 40.0, kpv: 0.05, kiv: 4.5}
    converter: {v_dc_v: 900, m_f: 39}
