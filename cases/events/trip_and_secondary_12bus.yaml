# Events for hierarchical_12bus.yaml: unit DG5 trips at t = 0.5 s, the secondary control is
# switched off at t = 2 s (the frequency falls to the droop value) and on again at t = 4 s.
events:
  - {t_s: 0.5, disconnect: DG5}
  - {t_s: 2.0, secondary: off}
  - {t_s: 4.0, secondary: on}
