# A DQN trained outside torchrl_fusion (examples/own_dqn/train_dqn.py: plain torchrl) personalised from the Minari
# dataset of its own episodes: keep the cart on the right half of the track (the CartPole example's wish).
# Run from the repository root, after the training script:
#   PYTHONPATH=examples python recipes/quickstart.py --config-dir examples/own_dqn/configs --config-name own_dqn
# The task stage trains nothing: it imports task.policy and task.episodes (the wish's signals, cart_right and
# cart_position, are not in the dataset: the registration's CartSide transform computes them from the observations).
defaults:
  - /pipeline_schema
  - /_hydra
  - _self_
run:
  dir: runs/own_dqn/personalised
env:
  registration:
    _target_: cartpole_wish.cartpole
    max_steps: 200
    right_of: 0.0
  num_envs: 8
task:
  hidden: [128, 128]         # the architecture train_dqn.py trained (the state dict must fit it)
  policy: runs/own_dqn/user/dqn.pt
  episodes:
    format: minari
    dataset_id: user/cartpole-dqn-v0
    path: runs/own_dqn/user/minari
  eval_episodes: 16
intent:
  mode: right                # the registration's wish: +1 per step with the cart right of x = 0
  episodes: all              # every imported episode, scored by the simulated human
  updates: 2000
morl:
  updates: 3000
evaluate:
  methods: [dqn, rudder, morl, static, dynamic]
  seeds: 10
  episodes: 32
  num_envs: 8
