title: 'Highway at 300 episodes per method: Table 4, binary feedback and the conflict row, hand-tuned against calibrated'
description: |
  The committed checkpoints of `highway_table4` (three modes), `highway_binary` and `highway_conflict`, evaluated at
  10 seeds × 30 episodes (seeds 100…109) instead of 3 × 8 (10 × 10 for binary): hand-tuned fusion settings (chosen on
  tuning seeds 500–501, never reported) against every setting calibrated from the stored episodes. No training of its
  own. The binary and conflict rows add RUDDER on their own intent models, so that their adherence gap is measured.
  DQN is evaluated once, in the preference run; the other runs borrow its per-seed rows (`dqn_from`: the same task
  checkpoint, env and seeds, and every metric is measured for every method).
runs:
- name: preference
  label: Preference (hand-tuned temperatures)
  base: ../highway_table4/preference.yaml
  overrides: [evaluate.seeds=10, evaluate.episodes=30, 'evaluate.methods=[dqn,rudder,morl,dynamic]']
  paper: &preference
    dqn: {desired_lane_visits: 10.9 ± 0.49, hits: 0.07 ± 0.02, score: 40.25 ± 0.64}
    rudder: {desired_lane_visits: 31.84 ± 3.45, hits: 0.30 ± 0.06, score: 28.45 ± 1.65}
    morl: {desired_lane_visits: 11.58 ± 1.12, hits: 0.07 ± 0.01, score: 38.14 ± 0.30}
    dynamic: {desired_lane_visits: 29.91 ± 1.38, hits: 0.06 ± 0.01, score: 39.27 ± 0.59}
# fusion.intent_values=rudder: measured before intent_values: auto became the default (calibration.json holds that choice).
- name: preference_calibrated
  label: Preference (calibrated from stored data)
  base: ../highway_table4/preference.yaml
  baselines_from: preference
  overrides: [evaluate.seeds=10, evaluate.episodes=30, fusion.t_task=null, fusion.t_min=null, fusion.t_max=null,
              fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *preference
- name: avoidance
  label: Avoidance (hand-tuned temperatures)
  base: ../highway_table4/avoidance.yaml
  dqn_from: preference
  overrides: [evaluate.seeds=10, evaluate.episodes=30, 'evaluate.methods=[rudder,morl,dynamic]']
  paper: &avoidance
    dqn: {undesired_lane_visits: 10.59 ± 0.96, hits: 0.11 ± 0.01, score: 39.59 ± 0.46}
    rudder: {undesired_lane_visits: 0.00 ± 0.00, hits: 0.73 ± 0.11, score: 18.43 ± 2.54}
    morl: {undesired_lane_visits: 5.80 ± 1.07, hits: 0.14 ± 0.23, score: 37.44 ± 0.52}
    dynamic: {undesired_lane_visits: 0.19 ± 0.11, hits: 0.09 ± 0.02, score: 38.80 ± 0.51}
- name: avoidance_calibrated
  label: Avoidance (calibrated from stored data)
  base: ../highway_table4/avoidance.yaml
  baselines_from: avoidance
  overrides: [evaluate.seeds=10, evaluate.episodes=30, fusion.t_task=null, fusion.t_min=null, fusion.t_max=null,
              fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *avoidance
- name: mixed
  label: Mixed (hand-tuned temperatures)
  base: ../highway_table4/mixed.yaml
  dqn_from: preference
  overrides: [evaluate.seeds=10, evaluate.episodes=30, 'evaluate.methods=[rudder,morl,dynamic]']
  paper: &mixed
    dqn: {desired_lane_visits: 11.83 ± 0.64, undesired_lane_visits: 9.59 ± 0.82, hits: 0.08 ± 0.02, score: 40.06 ± 0.79}
    rudder: {desired_lane_visits: 26.26 ± 5.90, undesired_lane_visits: 0.00 ± 0.00, hits: 0.50 ± 0.12, score: 24.67 ± 3.00}
    morl: {desired_lane_visits: 12.61 ± 1.20, undesired_lane_visits: 12.36 ± 1.58, hits: 0.07 ± 0.01, score: 36.97 ± 0.59}
    dynamic: {desired_lane_visits: 25.21 ± 2.55, undesired_lane_visits: 0.27 ± 0.06, hits: 0.07 ± 0.04, score: 39.15 ± 0.49}
- name: mixed_calibrated
  label: Mixed (calibrated from stored data)
  base: ../highway_table4/mixed.yaml
  baselines_from: mixed
  overrides: [evaluate.seeds=10, evaluate.episodes=30, fusion.t_task=null, fusion.t_min=null, fusion.t_max=null,
              fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *mixed
- name: binary
  label: Preference, binary feedback (hand-tuned temperatures)
  base: ../highway_binary/preference.yaml
  dqn_from: preference
  overrides: [evaluate.seeds=10, evaluate.episodes=30, 'evaluate.methods=[rudder,dynamic]']
  paper: &binary
    dqn: {desired_lane_percent: 21.8 ± 0.98, hits: 0.07 ± 0.02, score: 40.25 ± 0.64}
    dynamic: {desired_lane_percent: 60.78 ± 13.66, hits: 0.06 ± 0.02, score: 38.28 ± 0.58}
- name: binary_calibrated
  label: Preference, binary feedback (calibrated from stored data)
  base: ../highway_binary/preference.yaml
  baselines_from: binary
  overrides: [evaluate.seeds=10, evaluate.episodes=30, fusion.t_task=null, fusion.t_min=null, fusion.t_max=null,
              fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *binary
- name: conflict
  label: Preference + speed limit (hand-tuned temperatures)
  base: ../highway_conflict/preference.yaml
  dqn_from: preference
  overrides: [evaluate.seeds=10, evaluate.episodes=30, 'evaluate.methods=[rudder,dynamic]']
  paper: &conflict
    dqn: {desired_lane_percent: 18.2 ± 4.24, speed_violations_percent: 15.72 ± 1.07, hits: 0.04 ± 0.02, score: 38.84 ± 0.51}
    dynamic: {desired_lane_percent: 57.14 ± 8.52, speed_violations_percent: 0.00 ± 0.00, hits: 0.02 ± 0.02, score: 34.92 ± 0.70}
- name: conflict_calibrated
  label: Preference + speed limit (calibrated from stored data)
  base: ../highway_conflict/preference.yaml
  baselines_from: conflict
  overrides: [evaluate.seeds=10, evaluate.episodes=30, fusion.t_task=null, fusion.t_min=null, fusion.t_max=null,
              fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder, 'evaluate.methods=[dynamic]']
  paper: *conflict
