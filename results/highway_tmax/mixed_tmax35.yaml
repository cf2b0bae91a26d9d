# T_max sweep, mixed mode, T_max = 35.
defaults: ../highway_table4/mixed.yaml
run:
  dir: results/highway_tmax/mixed_tmax35
  inherit:
  - results/highway_table4/mixed
  - results/highway/task
fusion:
  t_max: 35.0
evaluate:
  methods:
  - dynamic
