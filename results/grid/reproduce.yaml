title: 2D navigation task policy (DQN)
description: The task policy and trajectory storage every grid table starts from; no table of its own.
runs:
  - {name: task, train: [task], evaluate: false}
