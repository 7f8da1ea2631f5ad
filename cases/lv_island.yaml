# The European LV test feeder (IEEE PES distribution test feeders, 2015; OpenDSS's
# Distrib/IEEETestCases/LVTestCase, shipped in cases/opendss/LVTestCase) as an islanded
# microgrid: its 11 kV source and its 800 kVA transformer taken out, three grid-forming droop
# units at its head (bus 1), its middle (bus 402) and its far end (bus 906), each behind a
# delta / grounded-wye interface transformer that gives the feeder's single-phase loads their
# return path, and rooftop PV on six of its 55 customers (cases/lv_island_hierarchical.yaml:
# the same under secondary control).
# Where the numbers come from:
#   network, loads (the feeder's snapshot, 58 kW and 19 kvar): the published feeder as it is;
#   units: 30 kVA each (the feeder's load shared three ways with margin), droop of 0.5 Hz and
#     5 % of 416 V at rated power (kp = 2 pi 0.5 / 30e3, kq = 0.05 * 416 / 30e3), chosen here;
#     LC filter 0.01 ohm / 1.5 mH / 50 uF (about 0.08 and 0.05 p.u. on 30 kVA, 416 V), chosen
#     here; inner-loop gains the thesis's Table 2.5 defaults;
#   interface transformers: 50 kVA, 4 % reactance, 0.5 % resistance per winding, chosen here;
#   PV: 3 kW at unity power factor on the phase of the customer it sits with, chosen here.
mgflow: 1
name: lv-island
network: opendss/LVTestCase/Master.dss
disable: [Vsource.source, Transformer.TR1]
base: {v_kv: 0.416, v_bases_kv: [0.416]}
buses:
  - {id: G1}
  - {id: G2}
  - {id: G3}
transformers:
  - {id: T1, w1: {bus: G1, conn: delta, kv: 0.416, kva: 50, pct_r: 0.5}, w2: {bus: "1", conn: wye, kv: 0.416, kva: 50, pct_r: 0.5}, xhl_pct: 4}
  - {id: T2, w1: {bus: G2, conn: delta, kv: 0.416, kva: 50, pct_r: 0.5}, w2: {bus: "402", conn: wye, kv: 0.416, kva: 50, pct_r: 0.5}, xhl_pct: 4}
  - {id: T3, w1: {bus: G3, conn: delta, kv: 0.416, kva: 50, pct_r: 0.5}, w2: {bus: "906", conn: wye, kv: 0.416, kva: 50, pct_r: 0.5}, xhl_pct: 4}
dgs:
  - {id: DG1, bus: G1, control: droop, kp: 1.0472e-4, kq: 6.933e-4, v_set_pu: 1.0, s_max_kva: 30, filter: {r_ohm: 0.01, l_mh: 1.5, c_uf: 50}}
  - {id: DG2, bus: G2, control: droop, kp: 1.0472e-4, kq: 6.933e-4, v_set_pu: 1.0, s_max_kva: 30, filter: {r_ohm: 0.01, l_mh: 1.5, c_uf: 50}}
  - {id: DG3, bus: G3, control: droop, kp: 1.0472e-4, kq: 6.933e-4, v_set_pu: 1.0, s_max_kva: 30, filter: {r_ohm: 0.01, l_mh: 1.5, c_uf: 50}}
sources:
  - {id: PV1, bus: "47", phases: b, kind: pq, v_kv: 0.23, p_kw: 3, q_kvar: 0}
  - {id: PV2, bus: "74", phases: a, kind: pq, v_kv: 0.23, p_kw: 3, q_kvar: 0}
  - {id: PV3, bus: "178", phases: b, kind: pq, v_kv: 0.23, p_kw: 3, q_kvar: 0}
  - {id: PV4, bus: "225", phases: a, kind: pq, v_kv: 0.23, p_kw: 3, q_kvar: 0}
  - {id: PV5, bus: "249", phases: b, kind: pq, v_kv: 0.23, p_kw: 3, q_kvar: 0}
  - {id: PV6, bus: "264", phases: c, kind: pq, v_kv: 0.23, p_kw: 3, q_kvar: 0}
