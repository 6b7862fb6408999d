# @package _global_
# The authors' learning settings (from their code), on top of any experiment:
# `python recipes/dqn.py --config-name task2_static_q preset=paper`. World, task, windows and networks
# are the experiment's (already the paper's). Slow by design: one env, one batch of 32 per 32 steps.
env:
  num_envs: 1              # one env
  max_steps: null          # the paper's episode length (500 go-to-goal, 600 tasks)
collector:
  total_frames: null       # the paper's episodes x max_steps (Task 2: 15,000 x 600)
  frames_per_batch: 32     # one update every 32 env steps
exploration:
  schedule: exponential    # eps = exp(-12 e / E) per episode e of E
  eps_init: 1.0
  eps_end: 0.001           # floor
  decay_rate: 12.0
  annealing_frames: null   # (linear schedules only)
buffer:
  size: 1_000_000          # replay 1e6
  batch_size: 32
  learning_starts: 32      # "random actions until the windows are full", then learn
loss:
  gamma: null              # the paper's discount (go-to-goal 0.98, tasks 0.99)
  double_dqn: false        # plain DQN
  loss_function: l2        # MSE
  n_steps: 1
  target_update: hard
  hard_update_interval: 2  # target copy every 50 env steps = every 1.56 updates of 32 steps; 2 is the nearest
  sink_penalty: 0.0        # the task's reward only
eval:
  interval_frames: 150_000
optim:
  lr: 1.0e-3
  max_grad_norm: null      # no clipping
  updates_per_batch: 1
