# An IEEE 4-bus-like feeder in phase coordinates: a 12.47 kV source, a line by sequence data,
# a grounded-wye step-down transformer, a four-wire line by its phase matrices and an
# unbalanced wye load with its neutral on the bus's, beside a single-phase load.
mgflow: 1
name: unbalanced-4bus
base: {f_hz: 60, v_kv: 12.47, v_bases_kv: [12.47, 4.16]}
buses:
  - {id: sourcebus}
  - {id: n2}
  - {id: n3, phases: abcn}
  - {id: n4, phases: abcn}
sources:
  - {id: grid, bus: sourcebus, kind: slack, v_pu: 1.0, mvasc3_mva: 2000, mvasc1_mva: 2100}
lines:
  - {id: line1, from: sourcebus, to: n2, length_km: 0.6096,
     r1_ohm_per_km: 0.19, x1_ohm_per_km: 0.40, r0_ohm_per_km: 0.59, x0_ohm_per_km: 1.33,
     c1_nf_per_km: 11.2, c0_nf_per_km: 5.2}
  - {id: line2, from: n3, to: n4, phases: abcn, length_km: 0.762, linecode: four_wire}
linecodes:
  - id: four_wire
    r_matrix_ohm_per_km: [[0.2], [0.06, 0.2], [0.06, 0.06, 0.2], [0.06, 0.06, 0.06, 0.37]]
    x_matrix_ohm_per_km: [[0.74], [0.33, 0.74], [0.29, 0.33, 0.74], [0.30, 0.28, 0.29, 0.78]]
transformers:
  - id: t1
    w1: {bus: n2, conn: wye, kv: 12.47, kva: 6000, pct_r: 0.5}
    w2: {bus: n3, phases: abcn, conn: wye, kv: 4.16, kva: 6000, pct_r: 0.5, rneut_ohm: 0}
    xhl_pct: 6
loads:
  - {id: load4, bus: n4, phases: abcn, v_kv: 4.16, p_kw: {a: 640, b: 900, c: 1190},
     q_kvar: {a: 400, b: 435, c: 390}}
  - {id: lamp, bus: n3, phases: b, v_kv: 2.4, p_kw: 100, q_kvar: 20, model: current}
