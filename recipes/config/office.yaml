# Base of the office experiments (office_task{1,2}_{1,4}dir): the schema's learning defaults, and evaluations of
# 256 episodes stepped together (the schema's 32), which choose the policy that is reported. On 32 fixed episodes
# the office's slips make the scores swing and the same few lucky episodes favour one policy: Task 1, one
# direction, seed 2, the same training to the episode (eval does not touch its random streams), chose the policy
# of 900,000 frames, which read 0.976 of the yardstick on 32 and scored 0.756 on the 256 held-out episodes; on
# 256 it chose the one of 1,350,000 frames, 0.803 on them and 0.820 held out. They cost 59 s of a 2,400 s run
# (the 32: 33 s).
defaults:
  - dqn
  - _self_

eval:
  episodes: 256
  num_envs: 256
