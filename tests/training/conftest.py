"""What several training tests replay: random moves in the office, which walk into S often and hit the time limit."""

from __future__ import annotations

import pytest
import torch

from torchrl_ltl.envs import make_product_env, office_model

TASK1 = "GF(Print & F(a | c)) & G !S"


@pytest.fixture(scope="module")
def office_random_rollout():
    """``[16 envs, 150 steps]`` of uniformly random moves on Task 1, four directions, 40-move episodes."""
    env = make_product_env(office_model("four_direction", task="task1"), TASK1, num_envs=16, max_steps=40, seed=0)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        return env.rollout(150, break_when_any_done=False)
