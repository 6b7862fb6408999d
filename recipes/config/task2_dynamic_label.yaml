# Task 2 with dynamic events ('suppress', see task2_dynamic_q), label history.
defaults:
  - grid                   # the grid experiments' learning settings (grid.yaml)
  - _self_
  - preset: null

name: task2_dynamic_label
paper_result: 224          # paper, label input, dynamic events 0.9
env:
  world: task_dynamic
  dynamic: suppress
  task: task2
  automaton: authors
  reward_mode: accepting
  history: label
  history_size: 3
