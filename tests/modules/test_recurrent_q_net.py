"""RecurrentQNet: its memory carried across steps, the same in step and sequence mode, restarted at each episode."""

from __future__ import annotations

import pytest
import torch
from torchrl.modules import LSTMModule, set_recurrent_mode

from torchrl_ltl.envs import make_product_env, office_model, paper_gridworld
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import MEMORY_KEYS, RecurrentQNet, make_egreedy_module, make_q_actor, make_q_net, memory_primer

TASK1 = "GF(Print & F(a | c)) & G !S"


def _office(num_envs: int = 4, memory=(1, 16), max_steps: int = 20):
    model = office_model("one_direction", task="task1")
    return make_product_env(model, TASK1, num_envs=num_envs, max_steps=max_steps, previous_action=True,
                            memory=memory, seed=0)  # fmt: skip


def _rollout(steps: int):
    """An office env, its untrained recurrent actor and a ``[env, time]`` rollout of it."""
    torch.manual_seed(0)
    env = _office()
    actor = make_q_actor("recurrent", env, memory_hidden=16)
    with torch.no_grad():
        return env, actor, env.rollout(steps, actor, break_when_any_done=False)


def test_step_mode_equals_sequence_mode_across_episodes():
    env, actor, rollout = _rollout(60)
    with torch.no_grad():
        assert int(rollout["is_init"][:, 1:].sum()) > 0  # episodes end inside the sequence (20-move episodes)
        with set_recurrent_mode(True):
            replayed = actor(rollout.clone())
    torch.testing.assert_close(replayed["action_value"], rollout["action_value"], atol=1e-5, rtol=1e-5)


def test_memory_restarts_at_each_reset_and_carries_otherwise():
    env, actor, rollout = _rollout(40)
    state = rollout["recurrent_state_h"]
    init = rollout["is_init"].squeeze(-1)
    assert bool((state[init] == 0).all())  # every first step of an episode starts from zeros
    assert bool((state[~init].abs().sum(-1) > 0).all())  # the others read the memory of the steps before

    td = env.reset()
    td["is_init"] = torch.zeros_like(td["is_init"])
    with torch.no_grad():
        values = [actor(td.clone().fill_(key, fill))["action_value"] for key in MEMORY_KEYS for fill in (0.0, 1.0)]
        assert not torch.allclose(values[0], values[1])  # the carried state changes the values
        td["is_init"] = torch.ones_like(td["is_init"])
        restarted = [actor(td.clone().fill_(MEMORY_KEYS[0], fill))["action_value"] for fill in (0.0, 1.0)]
    torch.testing.assert_close(restarted[0], restarted[1])  # at an episode's start the stored state is ignored


def test_primer_is_the_lstm_modules():
    net = RecurrentQNet(feature_dim=3, num_actions=2, history_vocab=2, memory_hidden=12, memory_layers=2)
    (lstm,) = [m for m in net.modules() if isinstance(m, LSTMModule)]
    ours, torchrls = memory_primer(2, 12).primers, lstm.make_tensordict_primer().primers
    assert sorted(ours.keys()) == sorted(torchrls.keys()) == sorted(MEMORY_KEYS)
    assert all(ours[key].shape == torchrls[key].shape == torch.Size([2, 12]) for key in MEMORY_KEYS)


def test_exploration_and_ids_window():
    # The ε-greedy module of make_q_actor works on it, and a window of observation ids is looked up.
    model = paper_gridworld("task")
    env = make_product_env(model, "GF(a & F b) & G !c", num_envs=6, window_of="observation_index",
                           memory=(1, 8), seed=0)  # fmt: skip
    actor = make_q_actor("recurrent", env, observation_features=model.features, memory_hidden=8)
    explore = make_egreedy_module(actor, eps_init=1.0, eps_end=1.0)
    with torch.no_grad():
        td = explore(actor(env.reset()))
    assert td["action"].shape == (6,) and bool(td["action_mask"].gather(-1, td["action"][:, None]).all())


def test_bad_inputs():
    with pytest.raises(ConfigError, match=r"has no \['is_init', 'recurrent_state_h', 'recurrent_state_c'\]"):
        make_q_actor("recurrent", _office(memory=None))
    with pytest.raises(ConfigError, match=r"make_q_net\('recurrent'\).*make_q_actor\('recurrent', env\)"):
        make_q_net("recurrent", feature_dim=3, num_actions=2, history_vocab=2)
    with pytest.raises(ConfigError, match=r"memory=64 must be \(memory_layers, memory_hidden\)"):
        _office(memory=64)
    with pytest.raises(ConfigError, match=r"memory_hidden must be an integer >= 1, got 0"):
        memory_primer(1, 0)
    with pytest.raises(ConfigError, match=r"kind='recurrent' needs a history"):
        make_q_actor("recurrent", _office(), history=None)
