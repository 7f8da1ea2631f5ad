# Meshed 12-bus islanded microgrid with hierarchical control (thesis section 2.6.1).
# Five hierarchically controlled units (HCPQ buses) and an AC voltage source (PV bus),
# frequency restoration at the common bus B12, voltage restoration at three PCCs.
# Where the numbers come from:
#   Table 2.5: 400 V, 50 Hz; filters 0.1 ohm / 1.8 mH / 27 uF; feeders 0.1 ohm /
#              1.25 mH; secondary gains kpw 0.02, kiw 4, kpv 0.2, kiv 4.
#   Table 2.6: restored voltages 1.05 (bus 3), 1.03 (bus 6), 1.02 (bus 9); PV bus at 1.0;
#              angles near 90 deg, so delta_m0 = 90 deg (the PLL locks on v_q).
#   Section 2.6: the 15 kW / pf 0.89 load at bus 4 and the nonlinear load of eq. 2.50-2.51.
#   Chosen by mgflow (the figure with them is missing): line data (12bus/lines.csv),
#   the linear loads, the droop gains (DG1 = DG2 and DG4 = DG5, as the equal voltages of
#   buses 1, 2 and of buses 7, 8 in Table 2.6 imply), the capacities (12, 12, 20, 10, 10 kVA), the PV
#   set-point.
mgflow: 1
name: hierarchical-12bus
base: {s_kva: 10, v_kv: 0.4, f_hz: 50}
buses: 12bus/buses.csv
lines: 12bus/lines.csv
loads: 12bus/loads.csv
sources: 12bus/sources.csv
dgs:
  - {id: DG1, bus: B3, control: hierarchical, kp: 1.25e-5, kq: 1.0e-3, v_set_pu: 1.0, s_max_kva: 12,
     filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}, feeder: {r_ohm: 0.1, l_mh: 1.25}}
  - {id: DG2, bus: B3, control: hierarchical, kp: 1.25e-5, kq: 1.0e-3, v_set_pu: 1.0, s_max_kva: 12,
     filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}, feeder: {r_ohm: 0.1, l_mh: 1.25}}
  - {id: DG3, bus: B6, control: hierarchical, kp: 0.625e-5, kq: 0.5e-3, v_set_pu: 1.0, s_max_kva: 20,
     filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}, feeder: {r_ohm: 0.1, l_mh: 1.25}}
  - {id: DG4, bus: B9, control: hierarchical, kp: 1.0e-5, kq: 0.8e-3, v_set_pu: 1.0, s_max_kva: 10,
     filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}, feeder: {r_ohm: 0.1, l_mh: 1.25}}
  - {id: DG5, bus: B9, control: hierarchical, kp: 1.0e-5, kq: 0.8e-3, v_set_pu: 1.0, s_max_kva: 10,
     filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}, feeder: {r_ohm: 0.1, l_mh: 1.25}}
secondary:
  frequency: {bus: B12, kp: 0.02, ki: 4.0, angle0_deg: 90}
  voltage:
    - {bus: B3, v_ref_pu: 1.05, kp: 0.2, ki: 4.0, dgs: [DG1, DG2]}
    - {bus: B6, v_ref_pu: 1.03, kp: 0.2, ki: 4.0, dgs: [DG3]}
    - {bus: B9, v_ref_pu: 1.02, kp: 0.2, ki: 4.0, dgs: [DG4, DG5]}
