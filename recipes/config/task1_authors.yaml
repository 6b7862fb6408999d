# Task 1, (GF a | GF b) & G !c, with the authors' automaton from Owl's ltl2ldba: q0 jumps (ε) to q1 (stay
# in a) or q2 (stay in b); the paper takes the ε-jumps on the env side at random (w.p. 0.05 per step from
# q0), so the network outputs the 4 moves only. Reward on every accepting step (every step in a or b once
# committed). The oracle chooses the jumps itself: an upper bound for random jumps.
defaults:
  - grid                   # the grid experiments' learning settings (grid.yaml)
  - _self_
  - preset: null

name: task1_authors
paper_result: 4546         # paper, q input
env:
  world: task
  task: task1
  automaton: authors
  reward_mode: accepting
  epsilon: random          # the paper's scheme
  epsilon_prob: 0.05       # the paper's jump probability
  history: q
  history_size: 5          # paper: k = 5 for Task 1
loss:
  # the grid's soft target updates at the slower tau of before: the env's random jumps make the targets noisy, and
  # with grid.yaml's 0.02 seeds 0-2 finished at 0.757, 0.716 and 0.627 of the oracle (0.908, 0.903, 0.804 with
  # this; RESULTS.md, Grid worlds)
  tau: 0.005
