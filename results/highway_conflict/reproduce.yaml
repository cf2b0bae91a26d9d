title: 'Highway: user intent in conflict with the task (speed limit)'
description: Preference for lane 2 plus a speed limit of 25 m/s scored as −1 per step above it (the task rewards speed). Own
  intent model (graded feedback).
runs:
- name: preference
  label: Preference + speed limit (hand-tuned temperatures)
  train:
  - intent
  paper: &preference
    dqn:
      desired_lane_percent: 18.2 ± 4.24
      speed_violations_percent: 15.72 ± 1.07
      hits: 0.04 ± 0.02
      score: 38.84 ± 0.51
    dynamic:
      desired_lane_percent: 57.14 ± 8.52
      speed_violations_percent: 0.00 ± 0.00
      hits: 0.02 ± 0.02
      score: 34.92 ± 0.70
# The same checkpoints with every fusion setting calibrated from the stored episodes (fusion.calibrate, no value
# chosen by running the env); DQN, RUDDER and MORL do not read the fusion settings and come from the hand-tuned run.
# fusion.intent_values=rudder: measured before intent_values: auto became the default (calibration.json holds that choice).
- name: preference_calibrated
  label: Preference + speed limit (calibrated from stored data)
  base: preference.yaml
  baselines_from: preference
  overrides: [fusion.t_task=null, fusion.t_min=null, fusion.t_max=null, fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *preference
