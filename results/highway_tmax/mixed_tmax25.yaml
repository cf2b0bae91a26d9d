# T_max sweep, mixed mode, T_max = 25.
defaults: ../highway_table4/mixed.yaml
run:
  dir: results/highway_tmax/mixed_tmax25
  inherit:
  - results/highway_table4/mixed
  - results/highway/task
fusion:
  t_max: 25.0
evaluate:
  methods:
  - dynamic
