# Fewer labels on Highway: Table 4's preference row with graded scores of only intent.episodes stored episodes (set per
# run, with the draw's seed intent.seed; README here), 3,000 updates (the pairwise row's), every fusion setting
# calibrated by the rules (as results/pairwise/highway_preference). Dynamic fusion only: DQN's per-seed rows are
# results/pairwise/highway_preference's (the same task checkpoint, env, seeds 100-109 and 30 episodes a seed).
defaults:
  - /highway_table4/preference@_here_
  - _self_
run:
  dir: results/label_budget/highway_graded_e200_s0
  inherit: [results/highway/task]
intent:
  episodes: 200
  updates: 3000
fusion:
  t_task: null
  t_min: null
  t_max: null
  eta: null
  slope: null
  intent_values: rudder
  calibration:
    select: rules
evaluate:
  methods: [dynamic]
  seeds: 10
  episodes: 30
