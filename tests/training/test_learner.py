"""DQNLearner: updates, a state that restores networks, optimiser, target counter and the configured lr, and the
learning-rate schedule."""

from __future__ import annotations

import pytest
import torch

from torchrl_ltl.envs import make_product_env, paper_gridworld
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.training import DQNLearner, LossConfig, OptimConfig


def _learner(lr: float = 1e-3, **optim) -> tuple[DQNLearner, torch.Tensor]:
    torch.manual_seed(0)
    env = make_product_env(paper_gridworld("task"), "GF(a & F b) & G !c", num_envs=8, seed=0)
    actor = make_q_actor("dual_lstm", env)
    batch = env.rollout(6, actor, break_when_any_done=False).reshape(-1)
    return DQNLearner(actor, LossConfig(gamma=0.99), OptimConfig(lr=lr, **optim)), batch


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


def test_learning_rate_schedule():
    learner, batch = _learner(lr=1e-3, lr_end=1e-4, lr_decay_fraction=0.25)
    rates = [learner.follow_schedule(frames, 1000) for frames in (0, 750, 875, 1000, 2000)]
    assert rates == [1e-3, 1e-3, 5.5e-4, 1e-4, 1e-4]  # constant, then linear over the last quarter, then held
    assert [g["lr"] for g in learner.optimizer.param_groups] == [1e-4]
    before = [p.detach().clone() for p in learner.loss.value_network_params.values(True, True)]
    learner.update(batch)  # Adam's first step moves each weight by about the learning rate
    after = learner.loss.value_network_params.values(True, True)
    step = max((p - b).abs().max() for p, b in zip(after, before, strict=True))
    assert 0 < step <= 1.5e-4

    constant, _ = _learner(lr=1e-3)
    assert constant.follow_schedule(1000, 1000) == 1e-3


def test_advantage_learning_lowers_each_target_by_the_action_gap():
    learner, batch = _learner()
    gapped = DQNLearner(learner.loss.value_network, LossConfig(gamma=0.99, action_gap=0.5), OptimConfig())
    gapped.loss.load_state_dict(learner.loss.state_dict())
    batch = batch.set("action", torch.randint(0, 4, batch["action"].shape, generator=torch.Generator().manual_seed(0)))
    reward = batch["next", "reward"].clone()
    lowered = gapped._advantage_learning(batch)
    assert torch.equal(batch["next", "reward"], reward)  # the replay sample itself is left as it was

    with torch.no_grad(), gapped.loss.target_value_network_params.to_module(gapped.loss.value_network):
        values = gapped.loss.value_network(batch.select("observation_window", "q_history", "action_mask"))[
            "action_value"
        ]
    gap = values.max(-1).values - values.gather(-1, batch["action"][:, None])[:, 0]
    torch.testing.assert_close(lowered["next", "reward"], reward - 0.5 * gap[:, None])
    greedy = batch["action"] == values.argmax(-1)
    assert greedy.any() and (~greedy).any()  # both kinds of action in the sample: no gap, and a positive one
    assert (gap[greedy] == 0).all() and (gap[~greedy] > 0).all()
    assert gapped.update(batch).isfinite()


def test_advantage_learning_refuses_a_recurrent_actor():
    env = make_product_env(paper_gridworld("task"), "GF(a & F b) & G !c", num_envs=2, seed=0, memory=(1, 8))
    actor = make_q_actor("recurrent", env, memory_hidden=8)
    with pytest.raises(ConfigError, match=r"loss\.action_gap=0\.5 with a recurrent actor"):
        DQNLearner(actor, LossConfig(gamma=0.99, action_gap=0.5), OptimConfig())
