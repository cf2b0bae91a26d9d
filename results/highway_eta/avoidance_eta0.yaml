# η sweep, avoidance mode, η = 0.
defaults: ../highway_table4/avoidance.yaml
run:
  dir: results/highway_eta/avoidance_eta0
  inherit:
  - results/highway_table4/avoidance
  - results/highway/task
fusion:
  eta: 0.0
evaluate:
  methods:
  - dynamic
