# Fewer labels: the grid's Table 2 preference row with graded scores of only intent.episodes stored episodes (set per
# run on the command line, with the draw's seed intent.seed; README here). Every fusion setting calibrated from the
# stored episodes: nothing chosen for these rows.
defaults:
  - /grid_table2/preference@_here_
  - _self_
run:
  dir: results/label_budget/graded_e50_s0
  inherit: [results/grid/task]
fusion:
  t_task: null
  t_min: null
  t_max: null
  eta: null
  slope: null
  # Measured with the calibration rules' own setting, before select: predicted became the default.
  calibration:
    select: rules
evaluate:
  methods: [dqn, dynamic]
