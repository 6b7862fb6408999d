# Office Task 2, (!(a | c) U Print) & (!Sply U (a | c)) & F Sply & G !S: printer first, then office a or c,
# then the supply station, never the storage room S. Four-direction observations (13 over 16 cells). Start:
# the hallway cell outside office d, (3, 1). Spot's automaton: 5 states (4 plus the sink), one acceptance
# set on the final loop, no ε-jumps; with one set the frontier reward is the accepting one: 10 on every step
# of the final loop (after Sply) that avoids S. Oracle (fully observable): 2,689.3 per 300-step episode, trap
# rate 0.04. The paper states no reward and no number for Task 2.
defaults:
  - office                 # evaluations of 256 episodes (office.yaml)
  - _self_
  - preset: null           # preset=paper: the authors' learning settings (one env, batch 32, exponential ε)

name: office_task2_4dir
paper_result: null         # the paper shows the learned path only
env:
  world: office            # torchrl_ltl.envs.office_model
  observation_setting: four_direction
  task: task2              # formula and start cell (outside office d) of the paper's Task 2
  automaton: spot          # LDGBA.from_ltl (the authors' office automata were not published)
  reward_mode: frontier    # = accepting here (one acceptance set)
  history: q               # the agent knows the task: automaton-state history
  history_size: 3          # k = 3, the paper's Task 2 value ("other settings as in Section 5a")
  max_steps: null          # the paper's 300 steps per episode
# Learning settings of the grid experiments (grid.yaml): with them this row went from 0.60 of the oracle in 3 M
# frames (1-step returns, target copies every 250 updates, batches of 256; seed 0) to 0.95, 0.50 and 0.43 in
# 1.5 M (seeds 0-2), seeds 1 and 2 to 0.86 and 0.96 when resumed to 3 M (RESULTS.md, Office).
collector:
  total_frames: 1_500_000  # half the paper's 10,000 episodes x 300 steps; ε anneals over the first 300,000
buffer:
  batch_size: 512
loss:
  gamma: null              # the paper's 0.99
  n_steps: 5               # the reward of the final loop reaches Print's doorway in fewer updates
  target_update: soft
  tau: 0.005
# A wider window network (LSTM(64) over the observations, Dense 128 -> Dense 64; 38,180 parameters against the
# paper's 4,772): seeds 1 and 2 reached 0.94 of the oracle by 450,000-600,000 frames and scored 0.959 and 0.932
# of the yardstick on their held-out episodes at 1.5 M, where the paper's network had 0.50 and 0.43 (RESULTS.md).
network:
  dual_lstm:
    observation_hidden: 64
    mlp_cells: [128, 64]
