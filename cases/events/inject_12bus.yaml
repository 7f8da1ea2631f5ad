# Events for hierarchical_12bus.yaml: a 0.001 p.u. current at 300 Hz into bus B3 from
# t = 0.1 s (the probe of `mgflow scan --units closed-loop`: after the transient, B3's
# voltage at 300 Hz over this current is the scanned Z(300 Hz)).
events:
  - {t_s: 0.1, inject: B3, i_pu: 0.001, f_hz: 300}
