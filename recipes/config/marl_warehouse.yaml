# recipes/marl_warehouse.py: the two-agent warehouse (paper Section 5c). Every knob, its default and range is
# in the typed schema torchrl_ltl.training.WarehouseConfig (torchrl_ltl/training/configs.py); this file sets
# what differs from it. `marl_preset=paper` restores the authors' learning settings.
# Run: `python recipes/marl_warehouse.py` (overrides as `key=value`, e.g. `seed=1 logger.backend=csv`).
defaults:
  - marl_warehouse_schema
  - _self_
  - marl_preset: null      # marl_preset=paper: the authors' learning settings (30,000 episodes x 300 steps)

name: marl_warehouse
collector:
  total_frames: 3_000_000  # joint env steps (each one step of both agents); null: the paper's 30,000 x 300 = 9 M
exploration:
  annealing_fraction: 0.3333333333   # ε reaches eps_end after a third of the run (1 M of 3 M frames)
eval:
  interval_frames: 250_000 # frames between evaluations
  episodes: 64             # episodes per evaluation (eval.seed: the same episodes each time)
  num_envs: 64
  final_episodes: 512      # episodes of the final evaluation (the results number)
checkpoint:
  interval_frames: 500_000

hydra:
  run:
    dir: ${run_dir}
  job:
    chdir: false
