title: 'Pong: binary feedback, preference mode'
description: The intent model trained on binary snippet labels (1 if ≥ 25 % of the snippet in the centre band, else 0).
runs:
- name: preference
  label: Preference, binary feedback
  train:
  - intent
  paper:
    dqn:
      desired_percent: 8.00 ± 0.63
      score: 0.57 ± 0.01
    dynamic:
      desired_percent: 42.54 ± 5.03
      score: 0.54 ± 0.05
