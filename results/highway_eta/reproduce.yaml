title: 'Highway: dynamic fusion for η ∈ {0, 1, 2} (the paper''s appendix)'
description: Dynamic fusion with Table 4's checkpoints and the sigmoid offset η varied (no training of its own).
runs:
- name: avoidance_eta0
  label: Avoidance, η = 0
  paper:
    dynamic:
      undesired_lane_visits: 0.28 ± 0.08
      hits: 0.06 ± 0.01
      score: 39.83 ± 0.59
  base: ../highway_table4/avoidance.yaml
  overrides:
  - fusion.eta=0.0
  - fusion.t_max=5.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: avoidance_eta1
  label: Avoidance, η = 1
  paper:
    dynamic:
      undesired_lane_visits: 0.35 ± 0.12
      hits: 0.08 ± 0.02
      score: 38.96 ± 0.87
  base: ../highway_table4/avoidance.yaml
  overrides:
  - fusion.eta=1.0
  - fusion.t_max=5.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: avoidance_eta2
  label: Avoidance, η = 2
  paper:
    dynamic:
      undesired_lane_visits: 0.19 ± 0.11
      hits: 0.09 ± 0.02
      score: 38.80 ± 0.51
  base: ../highway_table4/avoidance.yaml
  overrides:
  - fusion.eta=2.0
  - fusion.t_max=5.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: preference_eta0
  label: Preference, η = 0
  paper:
    dynamic:
      desired_lane_visits: 25.14 ± 1.44
      hits: 0.05 ± 0.02
      score: 40.02 ± 0.61
  base: ../highway_table4/preference.yaml
  overrides:
  - fusion.eta=0.0
  - fusion.t_max=5.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: preference_eta1
  label: Preference, η = 1
  paper:
    dynamic:
      desired_lane_visits: 24.90 ± 1.52
      hits: 0.10 ± 0.03
      score: 38.84 ± 0.84
  base: ../highway_table4/preference.yaml
  overrides:
  - fusion.eta=1.0
  - fusion.t_max=5.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: preference_eta2
  label: Preference, η = 2
  paper:
    dynamic:
      desired_lane_visits: 29.91 ± 1.38
      hits: 0.06 ± 0.01
      score: 39.27 ± 0.59
  base: ../highway_table4/preference.yaml
  overrides:
  - fusion.eta=2.0
  - fusion.t_max=5.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_eta0
  label: Mixed, η = 0
  paper:
    dynamic:
      desired_lane_visits: 21.52 ± 2.00
      undesired_lane_visits: 0.85 ± 0.33
      hits: 0.12 ± 0.01
      score: 38.50 ± 0.43
  base: ../highway_table4/mixed.yaml
  overrides:
  - fusion.eta=0.0
  - fusion.t_max=5.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_eta1
  label: Mixed, η = 1
  paper:
    dynamic:
      desired_lane_visits: 23.96 ± 1.67
      undesired_lane_visits: 0.56 ± 0.13
      hits: 0.07 ± 0.01
      score: 39.56 ± 0.45
  base: ../highway_table4/mixed.yaml
  overrides:
  - fusion.eta=1.0
  - fusion.t_max=5.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_eta2
  label: Mixed, η = 2
  paper:
    dynamic:
      desired_lane_visits: 25.21 ± 2.55
      undesired_lane_visits: 0.27 ± 0.06
      hits: 0.07 ± 0.04
      score: 39.15 ± 0.49
  base: ../highway_table4/mixed.yaml
  overrides:
  - fusion.eta=2.0
  - fusion.t_max=5.0
  - evaluate.methods=[dynamic]
  - evaluate.seeds=2
  - evaluate.episodes=4
