"""DQNLearner: updates, and a state that restores networks, optimiser, target counter and the configured lr."""

from __future__ import annotations

import torch

from torchrl_ltl.envs import make_product_env, paper_gridworld
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.training import DQNLearner, LossConfig, OptimConfig


def _learner(lr: float = 1e-3) -> tuple[DQNLearner, torch.Tensor]:
    torch.manual_seed(0)
    env = make_product_env(paper_gridworld("task"), "GF(a & F b) & G !c", num_envs=8, seed=0)
    actor = make_q_actor("dual_lstm", env)
    batch = env.rollout(6, actor, break_when_any_done=False).reshape(-1)
    return DQNLearner(actor, LossConfig(gamma=0.99), OptimConfig(lr=lr)), batch


def test_update_and_restore():
    learner, batch = _learner()
    for _ in range(3):
        loss = learner.update(batch)
    assert loss.shape == () and not loss.requires_grad and learner.updates == 3
    state = learner.state_dict()
    assert state["target_counter"] == 3 and state["updates"] == 3

    fresh, _ = _learner(lr=0.5)  # resumed with another learning rate: restored, then the new lr applies
    fresh.load_state_dict(state)
    assert fresh.updates == 3 and fresh.target_updater.counter == 3
    assert [g["lr"] for g in fresh.optimizer.param_groups] == [0.5]
    for key, value in learner.loss.state_dict().items():
        assert torch.equal(value, fresh.loss.state_dict()[key]), key
