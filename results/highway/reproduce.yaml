title: Highway task policy (DQN)
description: The task policy and trajectory storage every Highway table starts from; no table of its own.
runs:
  - {name: task, train: [task], evaluate: false}
