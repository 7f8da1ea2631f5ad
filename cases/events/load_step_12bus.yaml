# Events for hierarchical_12bus.yaml / droop_12bus.yaml: load L4 steps from 15 kW (pf 0.89)
# to 20 kW at the same power factor at t = 0.5 s, the RL load L6 doubles at t = 1.0 s.
events:
  - {t_s: 0.5, load: L4, p_kw: 20.0, q_kvar: 10.245}
  - {t_s: 1.0, load: L6, scale: 2.0}
