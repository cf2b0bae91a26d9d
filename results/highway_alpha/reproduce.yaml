title: 'Highway: MORL for α ∈ {0.3, 0.5, 0.7} (the paper''s appendix)'
description: MORL (r = α·r_env + (1 − α)·r_h, the paper's formula) retrained offline per α on Table 4's intent models; α =
  0.5 is Table 4's baseline.
runs:
- name: avoidance_alpha0.3
  label: Avoidance, α = 0.3
  train:
  - morl
  paper:
    morl:
      undesired_lane_visits: 16.25 ± 3.45
      hits: 0.15 ± 0.03
      score: 37.95 ± 0.68
  base: ../highway_table4/avoidance.yaml
  overrides:
  - morl.alpha=0.3
  - evaluate.methods=[morl]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: avoidance_alpha0.5
  label: Avoidance, α = 0.5
  train: []
  paper:
    morl:
      undesired_lane_visits: 5.80 ± 1.07
      hits: 0.14 ± 0.23
      score: 37.44 ± 0.52
  base: ../highway_table4/avoidance.yaml
  overrides:
  - morl.alpha=0.5
  - evaluate.methods=[morl]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: avoidance_alpha0.7
  label: Avoidance, α = 0.7
  train:
  - morl
  paper:
    morl:
      undesired_lane_visits: 2.75 ± 0.49
      hits: 0.47 ± 0.02
      score: 33.90 ± 0.91
  base: ../highway_table4/avoidance.yaml
  overrides:
  - morl.alpha=0.7
  - evaluate.methods=[morl]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: preference_alpha0.3
  label: Preference, α = 0.3
  train:
  - morl
  paper:
    morl:
      desired_lane_visits: 9.64 ± 0.79
      hits: 0.15 ± 0.02
      score: 37.58 ± 0.60
  base: ../highway_table4/preference.yaml
  overrides:
  - morl.alpha=0.3
  - evaluate.methods=[morl]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: preference_alpha0.5
  label: Preference, α = 0.5
  train: []
  paper:
    morl:
      desired_lane_visits: 11.58 ± 1.12
      hits: 0.07 ± 0.06
      score: 38.14 ± 0.30
  base: ../highway_table4/preference.yaml
  overrides:
  - morl.alpha=0.5
  - evaluate.methods=[morl]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: preference_alpha0.7
  label: Preference, α = 0.7
  train:
  - morl
  paper:
    morl:
      desired_lane_visits: 23.74 ± 1.58
      hits: 0.09 ± 0.01
      score: 38.42 ± 0.49
  base: ../highway_table4/preference.yaml
  overrides:
  - morl.alpha=0.7
  - evaluate.methods=[morl]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_alpha0.3
  label: Mixed, α = 0.3
  train:
  - morl
  paper:
    morl:
      desired_lane_visits: 11.90 ± 0.93
      undesired_lane_visits: 11.45 ± 1.27
      hits: 0.13 ± 0.02
      score: 38.03 ± 0.55
  base: ../highway_table4/mixed.yaml
  overrides:
  - morl.alpha=0.3
  - evaluate.methods=[morl]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_alpha0.5
  label: Mixed, α = 0.5
  train: []
  paper:
    morl:
      desired_lane_visits: 12.61 ± 1.20
      undesired_lane_visits: 12.36 ± 1.58
      hits: 0.07 ± 0.01
      score: 36.97 ± 0.59
  base: ../highway_table4/mixed.yaml
  overrides:
  - morl.alpha=0.5
  - evaluate.methods=[morl]
  - evaluate.seeds=2
  - evaluate.episodes=4
- name: mixed_alpha0.7
  label: Mixed, α = 0.7
  train:
  - morl
  paper:
    morl:
      desired_lane_visits: 23.18 ± 2.55
      undesired_lane_visits: 6.13 ± 1.47
      hits: 0.11 ± 0.03
      score: 37.64 ± 0.51
  base: ../highway_table4/mixed.yaml
  overrides:
  - morl.alpha=0.7
  - evaluate.methods=[morl]
  - evaluate.seeds=2
  - evaluate.episodes=4
