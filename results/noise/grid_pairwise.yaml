# Label noise on pairwise feedback: results/pairwise/grid_preference.yaml's 300 comparisons with a share of the
# answers flipped (intent.noise.flip_probability, set per run on the command line; README here).
defaults:
  - /pairwise/grid_preference@_here_
  - _self_
run:
  dir: results/noise/grid_pairwise_flip20
  inherit: [results/grid/task]
evaluate:
  methods: [dqn, dynamic]
