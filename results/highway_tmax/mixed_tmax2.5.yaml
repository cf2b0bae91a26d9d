# T_max sweep, mixed mode, T_max = 2.5 (below the paper's range: not in the paper).
defaults: ../highway_table4/mixed.yaml
run:
  dir: results/highway_tmax/mixed_tmax2.5
  inherit:
  - results/highway_table4/mixed
  - results/highway/task
fusion:
  t_max: 2.5
evaluate:
  methods:
  - dynamic
