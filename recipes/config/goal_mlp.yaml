# Go-to-goal, GF b on the go-to-goal map (start in a, reward 10 on every step in b), observation window
# only, network flattened window -> 16 -> 4 (the paper's DNN). The paper compares LSTM, CNN and DNN here.
defaults:
  - dqn
  - _self_
  - preset: null

name: goal_mlp
paper_result: 3536         # paper, mlp
env:
  world: goal
  task: goal
  automaton: spot          # GF b: one state, one acceptance set
  reward_mode: accepting
  history: null            # the window only
network:
  kind: mlp
collector:
  total_frames: 500_000    # the paper's 1,000 episodes x 500 steps
exploration:
  annealing_fraction: 0.3   # anneal ε over the first 150,000 of the 500,000 frames
eval:
  interval_frames: 50_000
