# The network of hierarchical_12bus.yaml (same CSV tables, same units and gains) with
# primary droop control only: no secondary control, so the frequency is an unknown and
# the angle of DG1's capacitor node is the reference (thesis eq. 2.33, section 2.6.3).
mgflow: 1
name: droop-12bus
base: {s_kva: 10, v_kv: 0.4, f_hz: 50}
buses: 12bus/buses.csv
lines: 12bus/lines.csv
loads: 12bus/loads.csv
sources: 12bus/sources.csv
dgs:
  - {id: DG1, bus: B3, control: droop, kp: 1.25e-5, kq: 1.0e-3, v_set_pu: 1.0, s_max_kva: 12,
     filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}, feeder: {r_ohm: 0.1, l_mh: 1.25}}
  - {id: DG2, bus: B3, control: droop, kp: 1.25e-5, kq: 1.0e-3, v_set_pu: 1.0, s_max_kva: 12,
     filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}, feeder: {r_ohm: 0.1, l_mh: 1.25}}
  - {id: DG3, bus: B6, control: droop, kp: 0.625e-5, kq: 0.5e-3, v_set_pu: 1.0, s_max_kva: 20,
     filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}, feeder: {r_ohm: 0.1, l_mh: 1.25}}
  - {id: DG4, bus: B9, control: droop, kp: 1.0e-5, kq: 0.8e-3, v_set_pu: 1.0, s_max_kva: 10,
     filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}, feeder: {r_ohm: 0.1, l_mh: 1.25}}
  - {id: DG5, bus: B9, control: droop, kp: 1.0e-5, kq: 0.8e-3, v_set_pu: 1.0, s_max_kva: 10,
     filter: {r_ohm: 0.1, l_mh: 1.8, c_uf: 27}, feeder: {r_ohm: 0.1, l_mh: 1.25}}
