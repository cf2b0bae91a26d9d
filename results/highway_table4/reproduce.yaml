title: 'Highway: avoidance, preference, mixed (the paper''s Table 4)'
description: DQN, RUDDER, MORL (α = 0.5) and dynamic fusion on one task policy (`results/highway/task`), one intent model
  and one MORL baseline per mode (graded feedback). Lane visits count steps (of at most 50) in the preferred lane 2 / avoided
  lane 0; hits = collisions per episode; score = the episode's return.
runs:
- name: avoidance
  label: Avoidance (hand-tuned temperatures)
  train:
  - intent
  - morl
  paper: &avoidance
    dqn:
      undesired_lane_visits: 10.59 ± 0.96
      hits: 0.11 ± 0.01
      score: 39.59 ± 0.46
    rudder:
      undesired_lane_visits: 0.00 ± 0.00
      hits: 0.73 ± 0.11
      score: 18.43 ± 2.54
    morl:
      undesired_lane_visits: 5.80 ± 1.07
      hits: 0.14 ± 0.23
      score: 37.44 ± 0.52
    dynamic:
      undesired_lane_visits: 0.19 ± 0.11
      hits: 0.09 ± 0.02
      score: 38.80 ± 0.51
- name: preference
  label: Preference (hand-tuned temperatures)
  train:
  - intent
  - morl
  paper: &preference
    dqn:
      desired_lane_visits: 10.9 ± 0.49
      hits: 0.07 ± 0.02
      score: 40.25 ± 0.64
    rudder:
      desired_lane_visits: 31.84 ± 3.45
      hits: 0.30 ± 0.06
      score: 28.45 ± 1.65
    morl:
      desired_lane_visits: 11.58 ± 1.12
      hits: 0.07 ± 0.01
      score: 38.14 ± 0.30
    dynamic:
      desired_lane_visits: 29.91 ± 1.38
      hits: 0.06 ± 0.01
      score: 39.27 ± 0.59
- name: mixed
  label: Mixed (hand-tuned temperatures)
  train:
  - intent
  - morl
  paper: &mixed
    dqn:
      desired_lane_visits: 11.83 ± 0.64
      undesired_lane_visits: 9.59 ± 0.82
      hits: 0.08 ± 0.02
      score: 40.06 ± 0.79
    rudder:
      desired_lane_visits: 26.26 ± 5.90
      undesired_lane_visits: 0.00 ± 0.00
      hits: 0.50 ± 0.12
      score: 24.67 ± 3.00
    morl:
      desired_lane_visits: 12.61 ± 1.20
      undesired_lane_visits: 12.36 ± 1.58
      hits: 0.07 ± 0.01
      score: 36.97 ± 0.59
    dynamic:
      desired_lane_visits: 25.21 ± 2.55
      undesired_lane_visits: 0.27 ± 0.06
      hits: 0.07 ± 0.04
      score: 39.15 ± 0.49
# The same checkpoints with every fusion setting calibrated from the stored episodes (fusion.calibrate, no value
# chosen by running the env); DQN, RUDDER and MORL do not read the fusion settings and come from the hand-tuned run.
# fusion.intent_values=rudder: measured before intent_values: auto became the default (calibration.json holds that choice).
- name: avoidance_calibrated
  label: Avoidance (calibrated from stored data)
  base: avoidance.yaml
  baselines_from: avoidance
  overrides: [fusion.t_task=null, fusion.t_min=null, fusion.t_max=null, fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *avoidance
- name: preference_calibrated
  label: Preference (calibrated from stored data)
  base: preference.yaml
  baselines_from: preference
  overrides: [fusion.t_task=null, fusion.t_min=null, fusion.t_max=null, fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *preference
- name: mixed_calibrated
  label: Mixed (calibrated from stored data)
  base: mixed.yaml
  baselines_from: mixed
  overrides: [fusion.t_task=null, fusion.t_min=null, fusion.t_max=null, fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *mixed
