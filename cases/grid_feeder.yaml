# A grid-connected 400 V feeder: the stiff grid behind the MV/LV transformer as a slack
# source, a voltage-controlling battery inverter (pv), a rooftop PV inverter injecting
# fixed P and Q (pq), one droop unit (with the grid holding f = f*, it injects p_set and
# follows its Q-V droop), and loads of every model (constant power, exponential,
# frequency-dependent, impedance). Line 0.2-0.4 ohm/km-class cable values with shunt
# capacitance on the first section. All numbers are chosen by mgflow as typical of such a
# feeder; none comes from the thesis.
mgflow: 1
name: grid-feeder
base: {s_kva: 100, v_kv: 0.4, f_hz: 50}
buses:
  - {id: B0}
  - {id: B1, vmin_pu: 0.95, vmax_pu: 1.05}
  - {id: B2, vmin_pu: 0.95, vmax_pu: 1.05}
  - {id: B3, vmin_pu: 0.95, vmax_pu: 1.05}
  - {id: B4, vmin_pu: 0.95, vmax_pu: 1.05}
  - {id: B5, vmin_pu: 0.95, vmax_pu: 1.05}
lines:
  - {id: L01, from: B0, to: B1, r_ohm: 0.032, x_ohm: 0.025, c_uf: 12.0, s_max_kva: 200}
  - {id: L12, from: B1, to: B2, r_ohm: 0.048, x_ohm: 0.022, s_max_kva: 150}
  - {id: L23, from: B2, to: B3, r_ohm: 0.060, l_mh: 0.08}
  - {id: L24, from: B2, to: B4, r_ohm: 0.070, l_mh: 0.09}
  - {id: L45, from: B4, to: B5, r_ohm: 0.050, l_mh: 0.07}
  - {id: L35, from: B3, to: B5, r_ohm: 0.090, l_mh: 0.12}
loads:
  - {id: LD1, bus: B1, p_kw: 30, q_kvar: 10}
  - {id: LD2, bus: B2, p_kw: 25, q_kvar: 12, alpha: 1.0, beta: 2.0}
  - {id: LD3, bus: B3, p_kw: 20, q_kvar: 8, alpha: 1.5, beta: 3.0, kpf: 1.0, kqf: -1.0}
  - {id: LD4, bus: B4, r_ohm: 8.0, l_mh: 10.0}
  - {id: LD5, bus: B5, p_kw: 15, q_kvar: 5}
sources:
  - {id: GRID, bus: B0, kind: slack, v_pu: 1.02, angle_deg: 0}
  - {id: BAT3, bus: B3, kind: pv, p_kw: 20, v_pu: 1.0, q_min_kvar: -40, q_max_kvar: 40}
  - {id: PV4, bus: B4, kind: pq, p_kw: 15, q_kvar: 0}
dgs:
  - {id: DG5, bus: B5, control: droop, kp: 2.0e-6, kq: 2.0e-4, v_set_pu: 1.0, p_set_kw: 10, s_max_kva: 30,
     feeder: {r_ohm: 0.02, l_mh: 0.3}}
