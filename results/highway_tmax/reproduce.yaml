title: 'Highway: dynamic fusion for T_max ∈ {1, 2.5} (ours) and {10, 15, 25, 35} (the paper''s appendix), mixed mode'
description: Dynamic fusion with Table 4's mixed-mode checkpoints and T_max varied (no training of its own).
runs:
- name: mixed_tmax1.0
  label: Mixed, T_max = 1.0 (not in the paper)
  base: ../highway_table4/mixed.yaml
  overrides:
  - fusion.t_max=1.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_tmax2.5
  label: Mixed, T_max = 2.5 (not in the paper)
  base: ../highway_table4/mixed.yaml
  overrides:
  - fusion.t_max=2.5
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_tmax10
  label: Mixed, T_max = 10
  paper:
    dynamic:
      desired_lane_visits: 19.21 ± 1.42
      undesired_lane_visits: 2.02 ± 0.43
      hits: 0.06 ± 0.02
      score: 40.12 ± 0.59
  base: ../highway_table4/mixed.yaml
  overrides:
  - fusion.t_max=10.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_tmax15
  label: Mixed, T_max = 15
  paper:
    dynamic:
      desired_lane_visits: 17.60 ± 0.90
      undesired_lane_visits: 3.42 ± 0.43
      hits: 0.09 ± 0.02
      score: 39.64 ± 0.45
  base: ../highway_table4/mixed.yaml
  overrides:
  - fusion.t_max=15.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_tmax25
  label: Mixed, T_max = 25
  paper:
    dynamic:
      desired_lane_visits: 9.53 ± 0.82
      undesired_lane_visits: 4.65 ± 0.52
      hits: 0.10 ± 0.02
      score: 39.51 ± 0.53
  base: ../highway_table4/mixed.yaml
  overrides:
  - fusion.t_max=25.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_tmax35
  label: Mixed, T_max = 35
  paper:
    dynamic:
      desired_lane_visits: 14.36 ± 0.65
      undesired_lane_visits: 5.32 ± 0.58
      hits: 0.10 ± 0.02
      score: 40.03 ± 0.59
  base: ../highway_table4/mixed.yaml
  overrides:
  - fusion.t_max=35.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
