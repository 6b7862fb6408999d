# Office Task 1, GF(Print & F(a | c)) & G !S, one-direction observations: each step the robot sees the element
# in one uniformly drawn direction, in the office with tables, paints and flowers (7 observations: hallway,
# wall, door, window, table, paint, flower). Much more aliasing than four_direction, the same task and
# automaton (Spot: one state, two acceptance sets, frontier reward). Start: office b. Oracle (fully
# observable, so the same as four_direction): 379.4 per 300-step episode, trap rate 0.11.
defaults:
  - office                 # evaluations of 256 episodes (office.yaml)
  - _self_
  - preset: null           # preset=paper: the authors' learning settings (one env, batch 32, exponential ε)

name: office_task1_1dir
paper_result: null         # the paper shows the learned path only
env:
  world: office            # torchrl_ltl.envs.office_model
  observation_setting: one_direction
  task: task1              # formula and start cell (office b) of the paper's Task 1
  automaton: spot          # LDGBA.from_ltl (the authors' office automata were not published)
  reward_mode: frontier    # pays the first Print and the first a | c of each round
  history: q               # the agent knows the task: q history (with the frontier's visited sets)
  history_size: 5          # k = 5, the paper's Task 1 value ("other settings as in Section 5a")
  max_steps: null          # the paper's 300 steps per episode
  previous_action: true    # each window slot holds its move too: one direction aliases too much without them
collector:
  total_frames: null       # the paper's 10,000 episodes x 300 steps = 3 M frames
loss:
  gamma: null              # the paper's 0.99
