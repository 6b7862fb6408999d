"""StatePrediction: the auxiliary state head of the window network, its errors, and its place in DQNLearner."""

from __future__ import annotations

import pytest
import torch

from torchrl_ltl.envs import make_product_env, paper_gridworld
from torchrl_ltl.errors import ConfigError, ShapeError
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.training import DQNConfig, DQNLearner, LossConfig, OptimConfig, StatePrediction, load_config

TASK = "GF(a & F b) & G !c"


def _setup(kind: str = "dual_lstm", weight: float = 1.0):
    torch.manual_seed(0)
    model = paper_gridworld("task")
    env = make_product_env(model, TASK, num_envs=16, seed=0)
    actor = make_q_actor(kind, env)
    batch = env.rollout(8, actor, break_when_any_done=False).reshape(-1)
    learner = DQNLearner(actor, LossConfig(gamma=0.99, state_prediction=weight), OptimConfig(lr=1e-2),
                         num_states=model.num_states)  # fmt: skip
    return model, actor, batch, learner


def test_the_head_learns_the_states_through_the_q_networks_representation():
    model, actor, batch, learner = _setup()
    head = learner.state_prediction
    assert head is not None and head.head.out_features == model.num_states
    lstm = actor.module[0].module.observation_lstm.weight_ih_l0
    with torch.no_grad():
        before_lstm, before = lstm.clone(), float(head(batch))
    for _ in range(150):
        learner.update(batch)
    with torch.no_grad():
        after = float(head(batch))
    # ln(num_states) is the cross-entropy of a uniform guess; the window tells most of the 8 steps' cells apart.
    assert before > 0.8 * torch.log(torch.tensor(float(model.num_states))) and after < 0.5 * before
    assert not torch.equal(lstm.detach(), before_lstm)  # the gradient reaches the LSTMs the Q head reads


def test_the_head_is_checkpointed_with_the_learner():
    _, _, batch, learner = _setup()
    learner.update(batch)
    state = learner.state_dict()
    _, _, _, fresh = _setup()
    fresh.load_state_dict(state)
    for key, value in learner.state_prediction.state_dict().items():
        assert torch.equal(value, fresh.state_prediction.state_dict()[key]), key
    assert "state_head" not in _setup(weight=0.0)[3].state_dict()


def test_without_the_weight_there_is_no_head_and_the_loss_is_the_dqn_loss():
    _, _, batch, learner = _setup(weight=0.0)
    assert learner.state_prediction is None
    torch.testing.assert_close(learner.loss_of(batch), learner.loss(batch)["loss"])


def test_refuses_a_network_without_a_representation_a_missing_state_and_states_out_of_range():
    model, _, batch, learner = _setup()
    env = make_product_env(model, TASK, num_envs=2, seed=0, history=None)
    with pytest.raises(ConfigError, match="exposes no representation"):
        StatePrediction(make_q_actor("mlp", env), model.num_states)
    with pytest.raises(ConfigError, match="the sample has no 'state'"):
        learner.state_prediction(batch.exclude("state"))
    with pytest.raises(ShapeError, match=rf"ids in \[0, {model.num_states}\)"):
        learner.state_prediction(batch.set("state", batch["state"] + model.num_states))
    with pytest.raises(ConfigError, match=r"num_states=model\.num_states"):
        DQNLearner(learner.loss.value_network, LossConfig(gamma=0.99, state_prediction=1.0), OptimConfig())
    recurrent = make_q_actor("recurrent", make_product_env(model, TASK, num_envs=2, seed=0, memory=(1, 8)),
                             memory_hidden=8)  # fmt: skip
    with pytest.raises(ConfigError, match="exposes no representation"):
        DQNLearner(recurrent, LossConfig(gamma=0.99, state_prediction=1.0), OptimConfig(), num_states=model.num_states)


def test_the_config_refuses_state_prediction_for_other_networks():
    with pytest.raises(ConfigError, match=r"loss\.state_prediction=1\.0 with network\.kind=recurrent"):
        load_config({"network": {"kind": "recurrent"}, "loss": {"state_prediction": 1.0}}, DQNConfig)
