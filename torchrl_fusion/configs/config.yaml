# Any built-in environment with the paper's settings: python recipes/<stage>.py env=grid|pong|highway [key=value ...].
# Every default is in torchrl_fusion/pipeline/config.py (the schema); env/<name>.yaml holds what an env changes.
defaults:
  - pipeline_schema
  - _hydra
  - env: grid
  - _self_
