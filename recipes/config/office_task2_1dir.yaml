# Office Task 2, (!(a | c) U Print) & (!Sply U (a | c)) & F Sply & G !S, one-direction observations: one
# uniformly drawn direction per step, in the office with tables, paints and flowers (7 observations). Start:
# the hallway cell outside office d, (3, 1). Spot's automaton: 5 states, one acceptance set (frontier =
# accepting: 10 per step of the final loop avoiding S). Oracle (fully observable, the same as
# four_direction): 2,689.3 per 300-step episode, trap rate 0.04.
defaults:
  - office                 # evaluations of 256 episodes (office.yaml)
  - _self_
  - preset: null           # preset=paper: the authors' learning settings (one env, batch 32, exponential ε)

name: office_task2_1dir
paper_result: null         # the paper shows the learned path only
env:
  world: office            # torchrl_ltl.envs.office_model
  observation_setting: one_direction
  task: task2              # formula and start cell (outside office d) of the paper's Task 2
  automaton: spot          # LDGBA.from_ltl (the authors' office automata were not published)
  reward_mode: frontier    # = accepting here (one acceptance set)
  history: q               # the agent knows the task: automaton-state history
  history_size: 3          # k = 3, the paper's Task 2 value ("other settings as in Section 5a")
  max_steps: null          # the paper's 300 steps per episode
  previous_action: true    # each window slot holds its move too: one direction aliases too much without them
# Learning settings of the grid experiments (grid.yaml), as office_task2_4dir: with them this row went from 0 to
# 0.18 of the oracle in 1.5 M frames (seed 0; RESULTS.md, Office).
collector:
  total_frames: 1_500_000  # half the paper's 10,000 episodes x 300 steps; ε anneals over the first 300,000
buffer:
  batch_size: 512
loss:
  gamma: null              # the paper's 0.99
  n_steps: 5
  target_update: soft
  tau: 0.005
# The wider window network of office_task2_4dir (LSTM(64) over the observations, Dense 128 -> Dense 64): seed 0
# scored 0.868 of the yardstick on its held-out episodes at 1.5 M frames, where the paper's network had 0.192
# and the recurrent network with TD(λ) targets 0.367 (RESULTS.md; one seed).
network:
  dual_lstm:
    observation_hidden: 64
    mlp_cells: [128, 64]
