# A small switched island for the periodic steady state (mgflow pss): three 10 kVA units
# under hierarchical control (frequency and voltage restoration at B2) through RL feeders
# to a three-bus ring, each bridge a two-level converter with sine-triangle PWM at
# m_f = 21 (1050 Hz), regular-sampled once per carrier.
# Where the numbers come from: filter inductor 0.1 ohm / 1.8 mH, feeders 0.1 ohm / 1.25 mH,
# kic, kpv, kiv from the thesis, Table 4.1. mgflow's choices: the lines, loads, droops, the
# DC link (700 V), a 100 uF filter capacitor and kpc = 1 V/A (with Table 4.1's 27 uF and
# kpc = 20 the sampled current loop diverges at a 1050 Hz carrier), line charging 5 uF so
# that every node is a capacitor state.
# What mgflow finds: Newton converges quadratically (4 iterations from the power flow) to
# an orbit that is UNSTABLE (max |mu| about 1.29): the averaged model is stable (mgflow
# modes), the sampled loops at m_f = 21 are not. At m_f = 100 the same case is stable.
mgflow: 1
name: pss-3dg
base: {s_kva: 30, v_kv: 0.4, f_hz: 50}

buses:
  - {id: B1}
  - {id: B2}
  - {id: B3}

lines:
  - {id: L12, from: B1, to: B2, r_ohm: 0.2, l_mh: 0.6, c_uf: 5}
  - {id: L23, from: B2, to: B3, r_ohm: 0.2, l_mh: 0.6, c_uf: 5}
  - {id: L13, from: B1, to: B3, r_ohm: 0.3, l_mh: 0.9, c_uf: 5}

loads:
  - {id: LD1, bus: B1, r_ohm: 25}
  - {id: LD2, bus: B2, p_kw: 8, q_kvar: 3}
  - {id: LD3, bus: B3, r_ohm: 30, l_mh: 30}

dgs:
  - id: DG1
    bus: B1
    control: hierarchical
    kp: 1.0e-4
    kq: 1.0e-3
    s_max_kva: 10
    filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 100}
    feeder: {r_ohm: 0.1, l_mh: 1.25}
    gains: {kpc: 1.0, kic: 40.0, kpv: 0.024, kiv: 4.5}
    converter: {v_dc_v: 700, m_f: 21}
  - id: DG2
    bus: B2
    control: hierarchical
    kp: 1.0e-4
    kq: 1.0e-3
    s_max_kva: 10
    filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 100}
    feeder: {r_ohm: 0.1, l_mh: 1.25}
    gains: {kpc: 1.0, kic: 40.0, kpv: 0.024, kiv: 4.5}
    converter: {v_dc_v: 700, m_f: 21}
  - id: DG3
    bus: B3
    control: hierarchical
    kp: 1.0e-4
    kq: 1.0e-3
    s_max_kva: 10
    filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 100}
    feeder: {r_ohm: 0.1, l_mh: 1.25}
    gains: {kpc: 1.0, kic: 40.0, kpv: 0.024, kiv: 4.5}
    converter: {v_dc_v: 700, m_f: 21}

secondary:
  frequency: {bus: B2, ki: 4.0, kp: 0.02}
  voltage:
    - {bus: B2, v_ref_pu: 1.0, ki: 4.0, kp: 0.2, dgs: [DG1, DG2, DG3]}
