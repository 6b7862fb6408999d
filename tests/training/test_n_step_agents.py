"""n-step samples of the warehouse: each agent's rewards summed along its env's row, one discount for the team."""

from __future__ import annotations

import torch

from torchrl_ltl.envs import make_warehouse_env
from torchrl_ltl.modules import agent_transitions
from torchrl_ltl.training import ReplayConfig, make_replay_buffer

GAMMA = 0.9
KEYS = [("agents", "state"), ("agents", "action"), ("next", "agents", "state"), ("next", "agents", "reward"),
        *[("next", k) for k in ("done", "terminated", "truncated")]]  # fmt: skip


def _rollout(steps: int = 120) -> torch.Tensor:
    env = make_warehouse_env(4, max_steps=40, seed=0)
    torch.manual_seed(0)
    # Random moves (the first 4 actions of each agent: no ε-jumps), 40-step episodes: three ends per row.
    return env.rollout(steps, lambda td: td.set(("agents", "action"), torch.randint(0, 4, (4, 2))),
                       break_when_any_done=False)  # fmt: skip


def test_each_agent_sums_its_own_rewards_over_the_window():
    rollout = _rollout()  # [env, time]
    rewards = rollout["next", "agents", "reward"].squeeze(-1)  # [env, time, agent]
    assert rewards.sum() > 0  # random moves deliver some boxes: the sums are not all zero
    n = 4
    buffer, store = make_replay_buffer(ReplayConfig(size=4096, batch_size=64), keys=KEYS, n_steps=n, gamma=GAMMA,
                                       reward_key=("agents", "reward"))  # fmt: skip
    buffer.extend(store(rollout.clone()))
    stored = buffer[:]
    done = rollout["next", "done"].squeeze(-1)
    checked = 0
    for env_row in range(rollout.shape[0]):
        for t in range(stored.shape[1]):
            sample = stored[env_row, t]
            k = int(sample["steps_to_next_obs"])
            assert 1 <= k <= n and not done[env_row, t : t + k - 1].any()
            discounts = GAMMA ** torch.arange(k, dtype=rewards.dtype)
            expected = (discounts[:, None] * rewards[env_row, t : t + k]).sum(0)  # [agent]
            torch.testing.assert_close(sample["next", "agents", "reward"].squeeze(-1), expected)
            target = rollout["next", "agents", "state"][env_row, t + k - 1]
            assert torch.equal(sample["next", "agents", "state"], target)
            checked += 1
    assert checked == rollout.shape[0] * (rollout.shape[1] - n)  # the last n steps wait for the next batch

    # Each agent's loss view keeps its own summed reward and the window's length, which the loss's discount reads.
    view = agent_transitions(buffer.sample(), 1)
    assert view["next", "reward"].shape == (64, 1) and view["steps_to_next_obs"].shape == (64,)
    assert set(view["steps_to_next_obs"].tolist()) <= set(range(1, n + 1))
