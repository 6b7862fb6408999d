# Office Task 1, GF(Print & F(a | c)) & G !S: fetch documents at the printer, deliver them to office a or c,
# again and again, never enter the storage room S. Four-direction observations: the cell's (N, W, S, E)
# elements, 13 distinct observations over the 16 cells (offices b and c look alike). Start: office b.
# Spot's automaton: one state with two acceptance sets (Print; a | c) plus the sink, no ε-jumps. The
# frontier reward pays the first Print and the first a | c of each round (the paper uses its redesigned
# reward on a hand-drawn automaton, same idea); the q history records q with the frontier's visited sets,
# which says what is due. Oracle (fully observable): 379.4 per 300-step episode, trap rate 0.11 (motion noise
# near S makes some violations unavoidable). The paper reports paths, no number for the office.
defaults:
  - office                 # evaluations of 256 episodes (office.yaml)
  - _self_
  - preset: null           # preset=paper: the authors' learning settings (one env, batch 32, exponential ε)

name: office_task1_4dir
paper_result: null         # the paper shows the learned path only
env:
  world: office            # torchrl_ltl.envs.office_model
  observation_setting: four_direction
  task: task1              # formula and start cell (office b) of the paper's Task 1
  automaton: spot          # LDGBA.from_ltl (the authors' office automata were not published)
  reward_mode: frontier    # pays each acceptance set once per round (see the comment above)
  history: q               # the agent knows the task: q history (with the frontier's visited sets)
  history_size: 5          # k = 5, the paper's Task 1 value ("other settings as in Section 5a")
  max_steps: null          # the paper's 300 steps per episode
collector:
  total_frames: null       # the paper's 10,000 episodes x 300 steps = 3 M frames
loss:
  gamma: null              # the paper's 0.99
