title: 'Pong: binary feedback, preference mode'
description: The intent model trained on binary snippet labels (1 if ≥ 25 % of the snippet in the centre band, else 0).
runs:
- name: preference
  label: Preference, binary feedback (hand-tuned temperatures)
  train:
  - intent
  paper: &preference
    dqn:
      desired_percent: 8.00 ± 0.63
      score: 0.57 ± 0.01
    dynamic:
      desired_percent: 42.54 ± 5.03
      score: 0.54 ± 0.05
# The same checkpoints with every fusion setting calibrated from the stored episodes (fusion.calibrate, no value
# chosen by running the env); DQN, RUDDER and MORL do not read the fusion settings and come from the hand-tuned run.
# fusion.intent_values=rudder: measured before intent_values: auto became the default (calibration.json holds that choice).
- name: preference_calibrated
  label: Preference, binary feedback (calibrated from stored data)
  base: preference.yaml
  baselines_from: preference
  overrides: [fusion.t_task=null, fusion.t_min=null, fusion.t_max=null, fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *preference
