# recipes/bullet_office.py: run an office policy on the PyBullet TurtleBot (torchrl_ltl.envs.bullet) through the
# same product, window and history transforms as its training, report what it achieved, draw its path. Every
# knob, its default and range is in the typed schema torchrl_ltl.training.BulletOfficeConfig.
#   python recipes/bullet_office.py run_dir=runs/office_task1_4dir/seed0                 # the run's model.pt
#   python recipes/bullet_office.py run_dir=runs/office_task1_4dir/seed0 policy=best     # its best evaluation
#   python recipes/bullet_office.py policy=oracle experiment=office_task1_4dir           # the exact oracle
defaults:
  - bullet_office_schema
  - _self_
  - override hydra/job_logging: stdout   # no log file of Hydra's own (outputs go to output_dir)

hydra:
  run:
    dir: .                 # Hydra writes nothing of its own (no .hydra/, no log file): outputs go to output_dir
  output_subdir: null
  job:
    chdir: false
