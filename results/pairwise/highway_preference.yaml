# Pairwise feedback on Highway's Table 4 preference row (the shared task run results/highway/task): 300 comparisons
# among the 2,000 episodes drawn, BradleyTerryLoss, 3,000 updates (the graded row's model took 12,000 on 2,000
# scores: 650 s; a pair batch costs twice an episode batch). Every fusion setting calibrated from the stored episodes
# (as results/highway_table4/preference_calibrated). Evaluated at the main rows' scale, 10 seeds × 30 episodes
# (results/highway_scale): at Table 4's 3 × 8 the gain over DQN was +5.0 [-0.7, 10.7] lane-2 steps, too wide to say.
defaults:
  - /highway_table4/preference@_here_
  - _self_
run:
  dir: results/pairwise/highway_preference
  inherit: [results/highway/task]
intent:
  feedback: pairwise
  pairs: 300
  updates: 3000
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
  seeds: 10
  episodes: 30
