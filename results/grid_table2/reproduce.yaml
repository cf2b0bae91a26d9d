title: "2D navigation: preference, mixed, avoidance (the paper's Table 2)"
description: |
  DQN, RUDDER, MORL (α = 0.5), static fusion (T_ψ = T_max / 2) and dynamic fusion on one task policy
  (`results/grid/task`), with one intent model and one MORL baseline per mode, each trained on 1,500 of the
  task run's stored episodes scored by the simulated human (graded feedback). Visits count steps in a region
  (of at most 20); `desired reached` is the fraction of episodes that enter the desired region at least once
  (not in the paper: the checkpoint reading of preference, used by this project's target); score = the
  fraction of episodes that reach the target.
runs:
  - name: preference
    label: Preference (hand-tuned temperatures)
    train: [intent, morl]
    paper: &preference
      dqn: {desired_visits: 0.085 ± 0.005, score: 1.000 ± 0.000}
      rudder: {desired_visits: 6.546 ± 0.342, score: 0.006 ± 0.005}
      morl: {desired_visits: 9.575 ± 0.021, score: 0.000 ± 0.000}
      static: {desired_visits: 3.788 ± 0.452, score: 0.602 ± 0.048}
      dynamic: {desired_visits: 1.459 ± 0.140, score: 1.000 ± 0.000}
  - name: mixed
    label: Mixed (hand-tuned temperatures)
    train: [intent, morl]
    paper: &mixed
      dqn: {desired_visits: 0.050 ± 0.003, undesired_visits: 0.183 ± 0.006, score: 1.000 ± 0.000}
      rudder: {desired_visits: 2.790 ± 0.311, undesired_visits: 0.000 ± 0.000, score: 0.007 ± 0.007}
      morl: {desired_visits: 0.192 ± 0.022, undesired_visits: 0.119 ± 0.016, score: 0.396 ± 0.035}
      static: {desired_visits: 1.116 ± 0.318, undesired_visits: 0.000 ± 0.000, score: 0.894 ± 0.035}
      dynamic: {desired_visits: 0.268 ± 0.058, undesired_visits: 0.000 ± 0.000, score: 1.000 ± 0.000}
  - name: avoidance
    label: Avoidance (hand-tuned temperatures)
    train: [intent, morl]
    paper: &avoidance
      dqn: {undesired_visits: 0.094 ± 0.006, score: 1.000 ± 0.000}
      rudder: {undesired_visits: 0.000 ± 0.000, score: 0.292 ± 0.055}
      morl: {undesired_visits: 0.026 ± 0.021, score: 0.894 ± 0.099}
      static: {undesired_visits: 0.005 ± 0.005, score: 1.000 ± 0.000}
      dynamic: {undesired_visits: 0.006 ± 0.005, score: 1.000 ± 0.000}
  # The same checkpoints with every fusion setting calibrated from the stored episodes (fusion.calibrate, no value
  # chosen by running the env); calibration.json in each run dir records what was measured and chosen.
  # fusion.intent_values=rudder: measured before intent_values: auto became the default (calibration.json holds that choice).
  - name: preference_calibrated
    label: Preference (calibrated from stored data)
    base: preference.yaml
    baselines_from: preference
    overrides: [fusion.t_task=null, fusion.t_min=null, fusion.t_max=null, fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder]
    paper: *preference
  - name: mixed_calibrated
    label: Mixed (calibrated from stored data)
    base: mixed.yaml
    baselines_from: mixed
    overrides: [fusion.t_task=null, fusion.t_min=null, fusion.t_max=null, fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder]
    paper: *mixed
  - name: avoidance_calibrated
    label: Avoidance (calibrated from stored data)
    base: avoidance.yaml
    baselines_from: avoidance
    overrides: [fusion.t_task=null, fusion.t_min=null, fusion.t_max=null, fusion.eta=null, fusion.slope=null, fusion.intent_values=rudder]
    paper: *avoidance
