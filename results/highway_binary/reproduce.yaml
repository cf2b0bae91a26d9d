title: 'Highway: binary feedback, preference mode'
description: The intent model trained on binary labels (1 if ≥ 25 % of the episode in lane 2, else 0) instead of graded scores.
runs:
- name: preference
  label: Preference, binary feedback
  train:
  - intent
  paper:
    dqn:
      desired_lane_percent: 21.8 ± 0.98
      hits: 0.07 ± 0.02
      score: 40.25 ± 0.64
    dynamic:
      desired_lane_percent: 60.78 ± 13.66
      hits: 0.06 ± 0.02
      score: 38.28 ± 0.58
