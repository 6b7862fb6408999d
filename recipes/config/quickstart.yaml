# Quickstart: the paper's Task 2 grid, GF(a & F b) & G !c, with Spot's LDGBA (one state with an acceptance set
# for a and one for b, paid by the frontier reward), a window of 5 noisy observations and the q history:
# task2_static_q_spot under its own name. About two minutes on one CPU thread; the learning settings are the
# grid experiments' (grid.yaml).
defaults:
  - task2_static_q_spot
  - _self_

name: quickstart
