# Go-to-goal, GF b on the go-to-goal map (start in a, reward 10 on every step in b), observation window
# only, network LSTM(20) -> 16 -> 4. The paper compares LSTM, CNN and DNN here.
defaults:
  - grid                   # the grid experiments' learning settings (grid.yaml)
  - _self_
  - preset: null

name: goal_lstm
paper_result: 4692         # paper, lstm
env:
  world: goal
  task: goal
  automaton: spot          # GF b: one state, one acceptance set
  reward_mode: accepting
  history: null            # the window only
network:
  kind: lstm
