# The laboratory microgrid of the thesis, chapter 3 (Microgrid Research Laboratory,
# Aalborg University): three droop-controlled 2.5 kVA inverters with LC filters and RL
# feeders to PCC1..PCC3, two RL lines PCC1-PCC2-PCC3, 119 ohm wye loads at PCC1 and
# PCC3, and a variable PQ load at PCC2.
# Where the numbers come from:
#   Table 3.1: 400 V, 50 Hz, S_max 2.5 kVA, filters 0.1 ohm / 1.25 mH / 27 uF,
#              feeders 0.1 ohm / 1.25 mH, lines 0.45 ohm / 1.45 mH, loads 119 ohm.
#   Table 3.2: kp = 1.25e-5 rad/s/W, kq = 1e-3 V/var (the nominal "conventional droop").
#   Table 3.3: efficiency curves eta_1..eta_3.
#   The PCC2 load (1.5 kW, 0.8 kvar) is the example value of the case format; the
#   thesis's load profile figure is missing. V* = 1 p.u. is the nominal set-point.
mgflow: 1
name: lab-3dg
base: {s_kva: 10, v_kv: 0.4, f_hz: 50}

buses:
  - {id: PCC1, vmin_pu: 0.95, vmax_pu: 1.05}
  - {id: PCC2, vmin_pu: 0.95, vmax_pu: 1.05}
  - {id: PCC3, vmin_pu: 0.95, vmax_pu: 1.05}

lines:
  - {id: L12, from: PCC1, to: PCC2, r_ohm: 0.45, l_mh: 1.45}
  - {id: L23, from: PCC2, to: PCC3, r_ohm: 0.45, l_mh: 1.45}

loads:
  - {id: R1, bus: PCC1, r_ohm: 119}
  - {id: V2, bus: PCC2, p_kw: 1.5, q_kvar: 0.8}
  - {id: R3, bus: PCC3, r_ohm: 119}

dgs:
  - id: DG1
    bus: PCC1
    control: droop
    kp: 1.25e-5
    kq: 1.0e-3
    v_set_pu: 1.0
    s_max_kva: 2.5
    filter: {r_ohm: 0.1, l_mh: 1.25, c_uf: 27}
    feeder: {r_ohm: 0.1, l_mh: 1.25}
    efficiency: {a1: 7.317, a0: -0.081, b1: 5.85, b0: 0.77}
  - id: DG2
    bus: PCC2
    control: droop
    kp: 1.25e-5
    kq: 1.0e-3
    v_set_pu: 1.0
    s_max_kva: 2.5
    filter: {r_ohm: 0.1, l_mh: 1.25, c_uf: 27}
    feeder: {r_ohm: 0.1, l_mh: 1.25}
    efficiency: {a1: 5.072, a0: -0.037, b1: 4.4, b0: 0.18}
  - id: DG3
    bus: PCC3
    control: droop
    kp: 1.25e-5
    kq: 1.0e-3
    v_set_pu: 1.0
    s_max_kva: 2.5
    filter: {r_ohm: 0.1, l_mh: 1.25, c_uf: 27}
    feeder: {r_ohm: 0.1, l_mh: 1.25}
    efficiency: {a1: 8.249, a0: -0.113, b1: 5.45, b0: 2.15}

opf:
  weights: {efficiency: 1.0, voltage: 100.0}   # the thesis does not give its weights: chosen so
                                             # that PCC voltages stay within 0.01 p.u. of nominal
  pcc: [PCC1, PCC2, PCC3]
  v_ref_pu: 1.0
  bounds:
    kp: [1.0e-6, 1.0e-4]
    kq: [1.0e-4, 1.0e-2]
    v_set_pu: [0.95, 1.05]
