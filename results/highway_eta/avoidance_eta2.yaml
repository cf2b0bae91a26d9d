# η sweep, avoidance mode, η = 2.
defaults: ../highway_table4/avoidance.yaml
run:
  dir: results/highway_eta/avoidance_eta2
  inherit:
  - results/highway_table4/avoidance
  - results/highway/task
fusion:
  eta: 2.0
evaluate:
  methods:
  - dynamic
