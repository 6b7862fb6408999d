"""A recurrent network learns from replayed sequences: the buffer cuts them, the learner burns in, configs check."""

from __future__ import annotations

import pytest
import torch
from torchrl.modules import set_recurrent_mode

from torchrl_ltl.envs import make_product_env, office_model
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.training import (
    DQNConfig,
    DQNLearner,
    LossConfig,
    OptimConfig,
    ReplayConfig,
    load_config,
    make_replay_buffer,
)

TASK1 = "GF(Print & F(a | c)) & G !S"


def _rollout(steps: int = 16, num_envs: int = 6):
    """A ``[env, time]`` batch of the one-direction office with 8-move episodes, and its recurrent actor."""
    torch.manual_seed(0)
    model = office_model("one_direction", task="task1")
    env = make_product_env(model, TASK1, num_envs=num_envs, max_steps=8, previous_action=True, memory=(1, 16),
                           seed=0)  # fmt: skip
    actor = make_q_actor("recurrent", env, memory_hidden=16)
    with torch.no_grad():
        batch = env.rollout(steps, actor, break_when_any_done=False)
    return actor, batch


def _keys(actor):
    obs = [*actor.in_keys, "action_mask"]
    return [*obs, "action", *[("next", k) for k in [*obs, "reward", "done", "terminated", "truncated"]]]


def test_buffer_holds_sequences_of_each_env():
    actor, batch = _rollout()
    buffer, store = make_replay_buffer(ReplayConfig(size=960, batch_size=32), keys=_keys(actor), gamma=0.99,
                                       sequence_length=8)  # fmt: skip
    stored = store(batch.clone())
    assert stored.batch_size == (12, 8)  # 6 envs x 16 steps = 12 sequences of 8
    # Row 1 of the stored sequences is env 0's steps 8..15, in order.
    torch.testing.assert_close(stored["observation_window"][1], batch["observation_window"][0, 8:])
    # The next steps' memory restarts where the root's does (the next value of a first step is the episode's).
    assert bool((stored["next", "is_init"] == (batch["next", "is_init"] | batch["is_init"]).reshape(12, 8, 1)).all())
    buffer.extend(stored)
    assert len(buffer) == 12 and buffer.sample().batch_size == (4, 8)  # 32 frames a sample
    with pytest.raises(ConfigError, match=r"16 steps per env cannot be cut into sequences of 5"):
        make_replay_buffer(ReplayConfig(), keys=_keys(actor), gamma=0.9, sequence_length=5)[1](batch.clone())
    with pytest.raises(ConfigError, match=r"n_steps=3 with sequence_length=8"):
        make_replay_buffer(ReplayConfig(), keys=["x"], gamma=0.9, n_steps=3, sequence_length=8)


def test_burn_in_steps_carry_no_loss():
    actor, batch = _rollout()
    _, store = make_replay_buffer(ReplayConfig(size=960, batch_size=32), keys=_keys(actor), gamma=0.99,
                                  sequence_length=8)  # fmt: skip
    sample = store(batch.clone())
    learner = DQNLearner(actor, LossConfig(gamma=0.99, burn_in=3), OptimConfig())
    base = learner.loss_of(sample.clone())
    early, late = sample.clone(), sample.clone()
    early["next", "reward"][:, :3] += 100.0  # only burn-in steps
    late["next", "reward"][:, 3:4] += 100.0
    torch.testing.assert_close(learner.loss_of(early), base)
    assert learner.loss_of(late) > base + 100.0


def test_recurrent_learner_fits_its_sequences():
    actor, batch = _rollout()
    _, store = make_replay_buffer(ReplayConfig(size=960, batch_size=32), keys=_keys(actor), gamma=0.99,
                                  sequence_length=8)  # fmt: skip
    sample = store(batch.clone())
    sample["next", "reward"] = torch.randn_like(sample["next", "reward"])  # targets the net must fit
    learner = DQNLearner(actor, LossConfig(gamma=0.99, burn_in=2), OptimConfig(lr=3e-3))
    first = [float(learner.update(sample)) for _ in range(3)]
    for _ in range(150):
        last = float(learner.update(sample))
    assert learner.recurrent and last < 0.5 * min(first)


def _step_losses(learner, sample):
    with set_recurrent_mode(True):
        return learner.loss(sample)["loss"].detach()


def test_lambda_targets_carry_rewards_back_along_sequences():
    actor, batch = _rollout()
    _, store = make_replay_buffer(ReplayConfig(size=960, batch_size=32), keys=_keys(actor), gamma=0.99,
                                  sequence_length=8)  # fmt: skip
    sample = store(batch.clone())
    bumped = sample.clone()
    bumped["next", "reward"][:, 5] += 100.0
    one_step = DQNLearner(actor, LossConfig(gamma=0.99), OptimConfig())
    zero = DQNLearner(actor, LossConfig(gamma=0.99, lmbda=1e-6), OptimConfig())
    lam = DQNLearner(actor, LossConfig(gamma=0.99, lmbda=0.9), OptimConfig())
    # TD(λ → 0) is the one-step target; a reward at step 5 moves no earlier step's one-step target.
    torch.testing.assert_close(_step_losses(zero, sample), _step_losses(one_step, sample))
    torch.testing.assert_close(_step_losses(one_step, bumped)[:, :5], _step_losses(one_step, sample)[:, :5])
    # TD(0.9) carries it back to step 3 wherever no episode ends at step 3 or 4 (the shift is about 0.9² × 100).
    open_rows = ~sample["next", "done"][:, 3:5].reshape(-1, 2).any(-1)
    assert bool(open_rows.any())
    moved = (_step_losses(lam, bumped) - _step_losses(lam, sample))[:, 3]
    assert bool((moved[open_rows].abs() > 100.0).all()) and bool((moved[~open_rows] == 0).all())
    window_actor = make_q_actor("dual_lstm", make_product_env(office_model("one_direction"), TASK1, num_envs=2))
    with pytest.raises(ConfigError, match=r"loss\.lmbda=0\.9: TD\(λ\) targets run along replayed sequences"):
        DQNLearner(window_actor, LossConfig(gamma=0.99, lmbda=0.9), OptimConfig())


@pytest.mark.parametrize(
    ("section", "match"),
    [
        ({"loss": {"lmbda": 0.8}}, r"loss\.lmbda=0\.8 with network\.kind=dual_lstm: only the recurrent network"),
        ({"loss": {"burn_in": 2}}, r"loss\.burn_in=2 with network\.kind=dual_lstm: only the recurrent network"),
        ({"buffer": {"sequence_length": 4}}, r"buffer\.sequence_length=4 with network\.kind=dual_lstm"),
        ({"network": {"kind": "recurrent"}, "loss": {"n_steps": 5}}, r"recurrent: loss\.n_steps=5"),
        (
            {"network": {"kind": "recurrent"}, "buffer": {"sequence_length": 3}},
            r"sequence_length=3 does not divide the 8 steps",
        ),
        ({"network": {"kind": "recurrent"}, "loss": {"burn_in": 8}}, r"burn_in=8 leaves no step of the 8-step"),
        ({"network": {"kind": "recurrent"}, "buffer": {"batch_size": 100}}, r"batch_size=100 is not a multiple of"),
        ({"network": {"kind": "recurrent"}, "env": {"history": None}}, r"env\.history=None with network\.kind="),
    ],
)
def test_sequence_settings_are_checked(section, match):
    with pytest.raises(ConfigError, match=match):
        load_config(section, DQNConfig)


def test_sequence_length_defaults_to_one_collector_batch():
    cfg = load_config({"network": {"kind": "recurrent"}, "collector": {"frames_per_batch": 1024}}, DQNConfig)
    assert cfg.sequence_length() == 1024 // cfg.env.num_envs and cfg.network.memory() == (1, 64)
    assert load_config({}, DQNConfig).sequence_length() is None
