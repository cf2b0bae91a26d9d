# Pairwise feedback on the grid's Table 2 preference row: the same stored episodes (results/grid/task) and draw of
# episodes as the graded row, but the simulated user answers 300 comparisons ("which of these two is closer to the
# wish?") instead of scoring episodes; BradleyTerryLoss learns from them. Every fusion setting calibrated from the
# stored episodes (as results/grid_table2/preference_calibrated): nothing chosen for this row.
defaults:
  - /grid_table2/preference@_here_
  - _self_
run:
  dir: results/pairwise/grid_preference
  inherit: [results/grid/task]
intent:
  feedback: pairwise
  pairs: 300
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
  methods: [dqn, rudder, static, dynamic]
