title: 'Highway at 300 episodes per method: Table 4 preference, hand-tuned against calibrated'
description: |
  The committed Table 4 (preference) checkpoints, evaluated at 10 seeds × 30 episodes (seeds 100…109) instead of
  3 × 8: hand-tuned fusion settings (T_max = 1 chosen on tuning seeds 500–501, never reported) against every setting
  calibrated from the stored episodes. No training of its own. Binary feedback at this scale is
  `results/highway_binary` itself.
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
- name: preference_calibrated
  label: Preference (calibrated from stored data)
  base: ../highway_table4/preference.yaml
  baselines_from: preference
  overrides: [evaluate.seeds=10, evaluate.episodes=30, fusion.t_task=null, fusion.t_min=null, fusion.t_max=null,
              fusion.eta=null, fusion.slope=null, 'evaluate.methods=[dynamic]']
  paper: *preference
