# Base of every recipes/dqn.py experiment: the typed schema torchrl_ltl.training.DQNConfig (every knob, its
# type, choices, default and range, each with a comment in torchrl_ltl/training/configs.py), and where Hydra
# writes. Not run on its own: run an experiment, e.g. `python recipes/dqn.py --config-name quickstart`;
# `--cfg job` prints the composed config. `null` means "the world's paper setting" where the schema says so.
defaults:
  - dqn_schema
  - _self_

hydra:
  run:
    dir: ${run_dir}        # Hydra's own record of the run (.hydra/) goes into the run folder
  job:
    chdir: false
