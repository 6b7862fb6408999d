# Quickstart: the paper's Task 2 grid, GF(a & F b) & G !c, with Spot's LDGBA (one state with an acceptance set
# for a and one for b, paid by the frontier reward), a window of 5 noisy observations and the q history.
# One and a half to two and a half minutes on one CPU thread; the same task at paper scale: task2_static_q_spot.
# What makes it fast, against that run: 200-step episodes (the oracle is computed for the same length),
# 5-step returns, two updates per collected batch instead of eight, soft target updates.
defaults:
  - dqn
  - _self_

name: quickstart
env:
  world: task
  task: task2
  automaton: spot
  reward_mode: frontier
  history: q
  max_steps: 200           # world moves per episode (the paper: 600)
collector:
  total_frames: 819_200    # 20 evaluations of 40,960 frames
exploration:
  annealing_fraction: 0.125   # ε reaches 0.05 after about 100,000 frames
buffer:
  size: 200_000            # the most recent ~200,000 frames (the checkpoint keeps the run folder small)
loss:
  n_steps: 5               # 5-step returns: the reward of a or b reaches the states before it sooner
  target_update: soft
  tau: 0.01
optim:
  updates_per_batch: 2     # 2 x 256 sampled per 512 frames collected
eval:
  interval_frames: 40_960
  episodes: 32
checkpoint:
  interval_frames: null    # one checkpoint, at the end (and on SIGINT / SIGTERM)
