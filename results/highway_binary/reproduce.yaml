title: 'Highway: binary feedback, preference mode'
description: The intent model trained on binary labels (1 if ≥ 25 % of the episode in lane 2, else 0) instead of graded scores.
runs:
- name: preference
  label: Preference, binary feedback (hand-tuned temperatures)
  train:
  - intent
  paper: &preference
    dqn:
      desired_lane_percent: 21.8 ± 0.98
      hits: 0.07 ± 0.02
      score: 40.25 ± 0.64
    dynamic:
      desired_lane_percent: 60.78 ± 13.66
      hits: 0.06 ± 0.02
      score: 38.28 ± 0.58
# The same checkpoints with every fusion setting calibrated from the stored episodes (fusion.calibrate, no value
# chosen by running the env); DQN, RUDDER and MORL do not read the fusion settings and come from the hand-tuned run.
# fusion.intent_values=rudder: measured before intent_values: auto became the default (calibration.json holds that choice).
- name: preference_calibrated
  label: Preference, binary feedback (calibrated from stored data)
  base: preference.yaml
  baselines_from: preference
  overrides: [fusion.t_task=null, fusion.t_min=null, fusion.t_max=null, fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *preference
