# Label noise on the grid's Table 2 preference row with binary feedback ("did the desired region fill at least 25 %
# of the episode?"): the same stored episodes (results/grid/task) and draw of 1,500 episodes as the graded row, a
# share of the labels flipped by the simulated user (intent.noise.flip_probability, set per run on the command line,
# README here). Every fusion setting calibrated from the stored episodes: nothing chosen for these rows.
defaults:
  - /grid_table2/preference@_here_
  - _self_
run:
  dir: results/noise/grid_binary_flip0
  inherit: [results/grid/task]
intent:
  feedback: binary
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
