# Task 2, static events; the agent sees the window and the history of received labels (it does not know
# the task: which of a / b is due follows from the last label seen). Same automaton and reward as
# task2_static_q, so the two share one oracle (381.5).
defaults:
  - grid                   # the grid experiments' learning settings (grid.yaml)
  - _self_
  - preset: null

name: task2_static_label
paper_result: 266          # paper, label input
env:
  world: task
  task: task2
  automaton: authors
  reward_mode: accepting
  history: label
  history_size: 3
