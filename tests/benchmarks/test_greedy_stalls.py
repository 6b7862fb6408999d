"""benchmarks/greedy_stalls.py: the moves that leave the agent in its cell, counted until each episode ends."""

from __future__ import annotations

import pytest
import torch
from tensordict.nn import TensorDictModule

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import make_product_env, paper_gridworld
from torchrl_ltl.evaluation import Oracle

from .conftest import import_benchmark


@pytest.fixture(scope="module")
def stalls():
    return import_benchmark("greedy_stalls").stalls


def test_the_oracle_rarely_stays_and_a_policy_pushing_up_stalls_at_the_top(stalls):
    model = paper_gridworld("task")
    task2 = LDGBA.from_ltl("GF(a & F b) & G !c", aps=model.aps)
    env = make_product_env(model, task2, num_envs=16, seed=0)
    oracle = stalls(env, Oracle(model, task2, gamma=0.99).policy(), episodes=16, steps=200, seed=3)
    assert oracle["stay_share"] < 0.02 and oracle["stalled_episodes"] == 0 and oracle["return_mean"] > 50

    up = TensorDictModule(lambda mask: torch.zeros(mask.shape[:-1], dtype=torch.long), ["action_mask"], ["action"])
    pushing = stalls(env, up, episodes=16, steps=200, seed=3)
    # Up moves 0.9 of the time and slips sideways otherwise: each episode reaches the top row (or the trap, where
    # its moves stop counting) and pushes into the wall there until the end.
    assert pushing["stay_share"] > 0.5 and pushing["stalled_episodes"] >= 8
    assert pushing["return_mean"] < oracle["return_mean"] / 4
    top_row = set(range(8))  # cells 0-7: row 0, right of the obstacle
    assert {cell for cell, _, _ in pushing["stays_at"]} <= top_row
