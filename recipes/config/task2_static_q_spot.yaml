# Task 2, static events, with Spot's LDGBA of GF(a & F b) & G !c: one state (plus the sink) with two
# acceptance sets, rewarded with the accepting frontier (10 for a, 10 for b per round; oracle 384.4).
# q alone is then constant; the q history records q with the frontier's visited sets (AutomatonHistory's
# visited_key, set by make_product_env), which says whether a or b is due. Compare with task2_static_q
# (the authors' two-state automaton).
defaults:
  - grid                   # the grid experiments' learning settings (grid.yaml)
  - _self_
  - preset: null

name: task2_static_q_spot
paper_result: 264          # paper, q input (with its own automaton)
env:
  world: task
  task: task2
  automaton: spot
  reward_mode: frontier
  history: q
  history_size: 3
