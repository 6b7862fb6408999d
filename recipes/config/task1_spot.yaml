# Task 1, (GF a | GF b) & G !c, with Spot's LDGBA: Spot finds a deterministic automaton (one state with an
# accepting loop on a | b, plus the sink), so there are no ε-jumps to take. Same reward as the authors'
# automaton once committed (every step in a or b), but no commitment is needed.
defaults:
  - grid                   # the grid experiments' learning settings (grid.yaml)
  - _self_
  - preset: null

name: task1_spot
paper_result: 4546         # paper, q input (with the authors' automaton)
env:
  world: task
  task: task1
  automaton: spot
  reward_mode: accepting
  epsilon: action          # ε-jumps as actions (this automaton has none)
  history: q
  history_size: 5
