title: "2D navigation: static fusion with T_ψ = T_min (the paper's appendix table)"
description: |
  Static fusion with the intent temperature fixed at T_min, on the checkpoints of `results/grid_table2`
  (no training of its own). The paper: the fused policy becomes dominated by the user's objective.
runs:
  - name: preference
    label: Preference
    paper: {static: {desired_visits: 4.987 ± 0.649, score: 0.284 ± 0.045}}
  - name: mixed
    label: Mixed
    paper: {static: {desired_visits: 2.372 ± 0.123, undesired_visits: 0.000 ± 0.000, score: 0.739 ± 0.014}}
  - name: avoidance
    label: Avoidance
    paper: {static: {undesired_visits: 0.000 ± 0.000, score: 0.974 ± 0.011}}
