# Task 2 with dynamic events, the 'suppress' model of the authors' code (which produced the paper's dynamic
# numbers): a cell's own event occurs w.p. 0.9, none w.p. 0.1. Override env.dynamic=swap for the paper's
# text (a <-> b swap w.p. 0.1; its optimum is about 1,070, not comparable with the paper's numbers).
defaults:
  - grid                   # the grid experiments' learning settings (grid.yaml)
  - _self_
  - preset: null

name: task2_dynamic_q
paper_result: 213          # paper, q input, dynamic events 0.9
env:
  world: task_dynamic
  dynamic: suppress
  task: task2
  automaton: authors
  reward_mode: accepting
  history: q
  history_size: 3
