# Task 2, GF(a & F b) & G !c, static events; the agent sees the window and its automaton-state history.
# Automaton: the authors' (q0 -a-> q1 -b-> q0, both accepting), so q says whether a or b is due. Spot's
# translation is one state with two acceptance sets (frontier reward), whose progress the q history then
# records through the visited sets (see task2_static_q_spot). Oracle: 381.5 per 600-step episode.
defaults:
  - grid                   # the grid experiments' learning settings (grid.yaml)
  - _self_
  - preset: null           # preset=paper: the authors' learning settings

name: task2_static_q
paper_result: 264          # paper, q input (mean of the last 100 points of its 10-episode training averages)
env:
  world: task
  task: task2
  automaton: authors
  reward_mode: accepting
  history: q
  history_size: 3          # paper: k = 3 for Task 2
