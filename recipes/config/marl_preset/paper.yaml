# @package _global_
# The authors' learning settings (from their code; the warehouse paper: 30,000 episodes x 300
# steps) on top of recipes/config/marl_warehouse.yaml: `python recipes/marl_warehouse.py marl_preset=paper`.
# World, task, windows and networks are already the paper's. Slow by design: one env, one batch of 32 per 32
# steps, 9 M joint steps.
env:
  num_envs: 1              # one env
collector:
  total_frames: null       # the paper's 30,000 episodes x 300 steps = 9 M joint steps
  frames_per_batch: 32     # one update of each agent every 32 env steps
exploration:
  schedule: exponential    # eps = exp(-12 e / E) per episode e of E
  eps_init: 1.0
  eps_end: 0.001           # floor
  decay_rate: 12.0
buffer:
  size: 1_000_000          # replay 1e6
  batch_size: 32
  learning_starts: 32      # "random actions until the windows are full", then learn
loss:
  double_dqn: false        # plain DQN
  loss_function: l2        # MSE
  target_update: hard
  hard_update_interval: 2  # target copy every 50 env steps = every 1.56 updates of 32 steps; 2 is the nearest
optim:
  lr: 1.0e-3
  max_grad_norm: null      # no clipping
  updates_per_batch: 1
