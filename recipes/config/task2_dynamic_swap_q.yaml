# Task 2 with dynamic events as the paper's text defines them ('swap'): at an a cell event a occurs w.p. 0.9
# and b w.p. 0.1, symmetrically at b cells. An optimal agent can then finish a -> b rounds without leaving
# the a area, so the optimum (about 1,070 per episode) is not comparable with the paper's dynamic numbers,
# which the authors' code produced with 'suppress' (task2_dynamic_q).
defaults:
  - grid                   # the grid experiments' learning settings (grid.yaml)
  - _self_
  - preset: null

name: task2_dynamic_swap_q
env:
  world: task_dynamic
  dynamic: swap
  task: task2
  automaton: authors
  reward_mode: accepting
  history: q
  history_size: 3
