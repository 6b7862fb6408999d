# Base of the paper's grid-world experiments (go-to-goal, Task 1, Task 2): the learning settings that take the
# greedy policy to 0.9 of the oracle within a few hundred thousand frames (benchmarks/time_to_quality.py).
# Not run on its own. What each setting buys, against the schema's defaults:
#   - 200-move training episodes: more starts, and the reward of a round reaches the start states sooner;
#     evaluations keep the paper's length (eval.steps: null), so ratios are to the oracle of that length;
#   - 5-step returns: the reward of a or b propagates five states per update instead of one;
#   - soft target updates (tau 0.02) instead of a copy every 250 updates: with 1-step returns and the copies,
#     the greedy policy fell from 0.9 to near 0 and back between evaluations; with tau 0.005 the target lagged
#     the online network by about 200 updates, and learning took off 40,000-180,000 frames later;
#   - batches of 512: the rare transitions into the trap are in every batch, so the trap rate keeps falling;
#   - ε reaches 0.05 after 100,000 frames, whatever the run's length;
#   - evaluations of 128 episodes: they choose the policy that is reported;
#   - a sink penalty of 5 (half a reward) on the learner's targets for entering the trap (c): without it the
#     greedy policies kept a 10-20 % trap rate on Task 2 (seeds 0-2: 0.849-0.893 of the oracle, two of three
#     reaching 0.9); with it 0.879-0.950, all three by 287,000 frames; 20 made them too cautious to find the
#     rewards (0.05 and 0.25 on seeds 1 and 2). Go-to-goal has no trap: there it changes nothing;
#   - a learner's discount of 0.97 (the task's, which the oracle and every ratio keep, stays the paper's): a move
#     into a wall costs 3 % of a state's value instead of 1 %, more than the Q-network's errors. With 0.99 the
#     greedy policies pushed into walls for most of their moves before taking off and again in their dips
#     (benchmarks/greedy_stalls.py); 12 of 15 Task 2 runs reached 0.9 of the oracle, with 0.97 14 of 15 (the
#     held-out trap rates rise from 0.4-8 % to 1-11 %); 0.95 takes off as early but is too short-sighted for some
#     seeds to find the rewards at all.
defaults:
  - dqn
  - _self_

env:
  max_steps: 200           # world moves per training episode (the paper: 500 go-to-goal, 600 tasks)
collector:
  total_frames: 409_600    # 20 evaluations of 20,480 frames
exploration:
  annealing_frames: 100_000
buffer:
  batch_size: 512
loss:
  gamma: 0.97
  n_steps: 5
  target_update: soft
  tau: 0.02
  sink_penalty: 5.0
eval:
  interval_frames: 20_480
  episodes: 128            # of the paper's length, stepped together: the best policy is chosen on 128 episodes,
  num_envs: 128            # not 32 (on 32 a few lucky trap-free episodes choose a weaker policy)
