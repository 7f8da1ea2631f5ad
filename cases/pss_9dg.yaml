# The thesis's chapter-4 system (mgflow pss): 9 hierarchically controlled units through RL
# feeders to their buses, the buses joined by RL lines in four feeders around a common AC
# bus (PCC) where the frequency restoration acts; voltage restoration at buses 4, 9, 13
# and 17 (the feeder ends), each driving the units of its feeder.
# From the thesis, Table 4.1: 400 V, 50 Hz, V_dc 1500 V, filters 0.1 ohm / 1.8 mH / 27 uF,
# feeders 0.1 ohm / 1.25 mH, kpc 20, kic 40, kpv 0.024, kiv 4.5 (the gains' defaults),
# frequency restoration kp 0.02 / ki 4, voltage restoration kp 0.2 / ki 4, carriers 10 kHz.
# Fig. 4.1 (the line data, the droops, the loads, V**) is missing from the thesis text, so
# these are mgflow's choice: the topology below, lines 0.12 ohm / 0.35 mH from the PCC and
# 0.2 ohm / 0.5 mH further out, each with 2 uF of charging (every node a capacitor state),
# four power loads of 9 to 15 kW and 3 kvar and four 14 ohm / 15 mH loads, droops kp
# 1e-4 to 2e-4 rad/s/W and kq 1e-3 to 2e-3 V/var, V** = 1 p.u.
# What mgflow finds: 210 states; from the power flow Newton goes 4.4e-3, 1.8e-6, 4.1e-11
# (2 iterations) to a stable orbit, max |mu| = 0.977; the bus fundamentals are within
# 3e-6 p.u. of the power flow.
mgflow: 1
name: pss-9dg
base: {s_kva: 100, v_kv: 0.4, f_hz: 50}
buses:
- {id: PCC}
- {id: B1}
- {id: B2}
- {id: B3}
- {id: B4}
- {id: B5}
- {id: B6}
- {id: B7}
- {id: B8}
- {id: B9}
- {id: B10}
- {id: B11}
- {id: B12}
- {id: B13}
- {id: B14}
- {id: B15}
- {id: B16}
- {id: B17}
lines:
- {id: L0_1, from: PCC, to: B1, r_ohm: 0.12, l_mh: 0.35, c_uf: 2}
- {id: L1_2, from: B1, to: B2, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L2_3, from: B2, to: B3, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L3_4, from: B3, to: B4, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L0_5, from: PCC, to: B5, r_ohm: 0.12, l_mh: 0.35, c_uf: 2}
- {id: L5_6, from: B5, to: B6, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L6_7, from: B6, to: B7, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L7_8, from: B7, to: B8, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L8_9, from: B8, to: B9, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L0_10, from: PCC, to: B10, r_ohm: 0.12, l_mh: 0.35, c_uf: 2}
- {id: L10_11, from: B10, to: B11, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L11_12, from: B11, to: B12, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L12_13, from: B12, to: B13, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L0_14, from: PCC, to: B14, r_ohm: 0.12, l_mh: 0.35, c_uf: 2}
- {id: L14_15, from: B14, to: B15, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L15_16, from: B15, to: B16, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
- {id: L16_17, from: B16, to: B17, r_ohm: 0.2, l_mh: 0.5, c_uf: 2}
loads:
- {id: LD2, bus: B2, p_kw: 9.0, q_kvar: 3.0}
- {id: LD4, bus: B4, r_ohm: 14.0, l_mh: 15.0}
- {id: LD7, bus: B7, p_kw: 11.0, q_kvar: 3.0}
- {id: LD9, bus: B9, r_ohm: 14.0, l_mh: 15.0}
- {id: LD11, bus: B11, p_kw: 13.0, q_kvar: 3.0}
- {id: LD13, bus: B13, r_ohm: 14.0, l_mh: 15.0}
- {id: LD15, bus: B15, p_kw: 15.0, q_kvar: 3.0}
- {id: LD17, bus: B17, r_ohm: 14.0, l_mh: 15.0}
dgs:
- id: DG1
  bus: B1
  control: hierarchical
  kp: 0.0001
  kq: 0.001
  s_max_kva: 15
  filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}
  feeder: {r_ohm: 0.1, l_mh: 1.25}
  converter: {v_dc_v: 1500, f_carrier_hz: 10000}
- id: DG2
  bus: B3
  control: hierarchical
  kp: 0.00012
  kq: 0.0012
  s_max_kva: 15
  filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}
  feeder: {r_ohm: 0.1, l_mh: 1.25}
  converter: {v_dc_v: 1500, f_carrier_hz: 10000}
- id: DG3
  bus: B5
  control: hierarchical
  kp: 0.00015
  kq: 0.0015
  s_max_kva: 15
  filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}
  feeder: {r_ohm: 0.1, l_mh: 1.25}
  converter: {v_dc_v: 1500, f_carrier_hz: 10000}
- id: DG4
  bus: B6
  control: hierarchical
  kp: 0.0001
  kq: 0.001
  s_max_kva: 15
  filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}
  feeder: {r_ohm: 0.1, l_mh: 1.25}
  converter: {v_dc_v: 1500, f_carrier_hz: 10000}
- id: DG5
  bus: B8
  control: hierarchical
  kp: 0.0002
  kq: 0.002
  s_max_kva: 15
  filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}
  feeder: {r_ohm: 0.1, l_mh: 1.25}
  converter: {v_dc_v: 1500, f_carrier_hz: 10000}
- id: DG6
  bus: B10
  control: hierarchical
  kp: 0.00012
  kq: 0.0012
  s_max_kva: 15
  filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}
  feeder: {r_ohm: 0.1, l_mh: 1.25}
  converter: {v_dc_v: 1500, f_carrier_hz: 10000}
- id: DG7
  bus: B12
  control: hierarchical
  kp: 0.00015
  kq: 0.0015
  s_max_kva: 15
  filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}
  feeder: {r_ohm: 0.1, l_mh: 1.25}
  converter: {v_dc_v: 1500, f_carrier_hz: 10000}
- id: DG8
  bus: B14
  control: hierarchical
  kp: 0.0001
  kq: 0.001
  s_max_kva: 15
  filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}
  feeder: {r_ohm: 0.1, l_mh: 1.25}
  converter: {v_dc_v: 1500, f_carrier_hz: 10000}
- id: DG9
  bus: B16
  control: hierarchical
  kp: 0.0002
  kq: 0.002
  s_max_kva: 15
  filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}
  feeder: {r_ohm: 0.1, l_mh: 1.25}
  converter: {v_dc_v: 1500, f_carrier_hz: 10000}
secondary:
  frequency: {bus: PCC, ki: 4.0, kp: 0.02}
  voltage:
  - bus: B4
    v_ref_pu: 1.0
    ki: 4.0
    kp: 0.2
    dgs: [DG1, DG2]
  - bus: B9
    v_ref_pu: 1.0
    ki: 4.0
    kp: 0.2
    dgs: [DG3, DG4, DG5]
  - bus: B13
    v_ref_pu: 1.0
    ki: 4.0
    kp: 0.2
    dgs: [DG6, DG7]
  - bus: B17
    v_ref_pu: 1.0
    ki: 4.0
    kp: 0.2
    dgs: [DG8, DG9]
