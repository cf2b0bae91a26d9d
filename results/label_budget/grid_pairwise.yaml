# Fewer comparisons: results/pairwise/grid_preference.yaml with intent.pairs pairs (set per run on the command line,
# with the draw's seed intent.seed; README here).
defaults:
  - /pairwise/grid_preference@_here_
  - _self_
run:
  dir: results/label_budget/pairwise_p50_s0
  inherit: [results/grid/task]
evaluate:
  methods: [dqn, dynamic]
