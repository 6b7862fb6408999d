"""SinkPenalty: sampled transitions into the rejecting sink pay it, discounted to the n-step return's start."""

from __future__ import annotations

import pytest
import torch

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.training import ReplayConfig, SinkPenalty, make_replay_buffer

KEYS = ["q", "action", *[("next", k) for k in ("q", "reward", "done", "terminated", "truncated")]]


@pytest.mark.parametrize("n_steps", [1, 4])
def test_samples_into_the_sink_pay_the_penalty(n_steps, office_random_rollout):
    rollout = office_random_rollout  # the buffer holds transitions into S and others
    config = ReplayConfig(size=4096, batch_size=512)
    plain, plain_store = make_replay_buffer(config, keys=KEYS, n_steps=n_steps, gamma=0.9)
    paying, paying_store = make_replay_buffer(config, keys=KEYS, n_steps=n_steps, gamma=0.9, sink_penalty=50.0)
    plain.extend(plain_store(rollout.clone()))
    paying.extend(paying_store(rollout.clone()))
    torch.manual_seed(1)
    a = plain.sample()
    torch.manual_seed(1)
    b = paying.sample()
    ended = a["next", "terminated"].reshape(-1)
    assert ended.any() and not ended.all()
    steps = a.get("steps_to_next_obs", torch.ones_like(a["q"])).reshape(-1).to(torch.float32)
    expected = a["next", "reward"].reshape(-1) - 50.0 * 0.9 ** (steps - 1) * ended
    torch.testing.assert_close(b["next", "reward"].reshape(-1), expected.to(b["next", "reward"].dtype))
    if n_steps > 1:  # some sink entries are the last of several steps, discounted
        assert bool((steps[ended] > 1).any())


@pytest.mark.parametrize("penalty", [0, -1.0, True])
def test_penalty_must_be_positive(penalty):
    with pytest.raises(ConfigError, match=r"penalty must be a number > 0"):
        SinkPenalty(penalty, gamma=0.9)
