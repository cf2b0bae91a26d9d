# T_max sweep, mixed mode, T_max = 15.
defaults: ../highway_table4/mixed.yaml
run:
  dir: results/highway_tmax/mixed_tmax15
  inherit:
  - results/highway_table4/mixed
  - results/highway/task
fusion:
  t_max: 15.0
evaluate:
  methods:
  - dynamic
