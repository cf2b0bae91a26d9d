title: 'Pong: preference (the paper''s Table 5)'
description: DQN, RUDDER, MORL (α = 0.5) and dynamic fusion on one task policy (`results/pong/task`). The intent model is
  trained on random 50-step snippets of stored episodes, each scored on its own steps. Desired percent = % of an episode's
  steps with the paddle in the centre band; score = the episode's return (1 win, 0 loss, 0.5 when truncated at 1,000 steps).
runs:
- name: preference
  label: Preference (hand-tuned temperatures)
  train:
  - intent
  - morl
  paper: &preference
    dqn:
      desired_percent: 8.00 ± 0.63
      score: 0.57 ± 0.01
    rudder:
      desired_percent: 89.99 ± 0.14
      score: 0.00 ± 0.00
    morl:
      desired_percent: 41.68 ± 0.02
      score: 0.00 ± 0.00
    dynamic:
      desired_percent: 55.60 ± 4.48
      score: 0.48 ± 0.02
# The same checkpoints with every fusion setting calibrated from the stored episodes (fusion.calibrate, no value
# chosen by running the env); DQN, RUDDER and MORL do not read the fusion settings and come from the hand-tuned run.
# fusion.intent_values=rudder: measured before intent_values: auto became the default (calibration.json holds that choice).
- name: preference_calibrated
  label: Preference (calibrated from stored data)
  base: preference.yaml
  baselines_from: preference
  overrides: [fusion.t_task=null, fusion.t_min=null, fusion.t_max=null, fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *preference
