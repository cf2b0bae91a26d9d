# Appendix: static fusion with T_ψ = T_min, mixed mode, on Table 2's checkpoints.
defaults:
  - /grid_table2/mixed@_here_
  - _self_
run:
  dir: results/grid_static_tmin/mixed
  inherit: [results/grid_table2/mixed, results/grid/task]
fusion:
  static_temperature: 0.05   # = fusion.t_min
evaluate:
  methods: [static]
