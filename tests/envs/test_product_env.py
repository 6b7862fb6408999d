"""make_product_env: the whole stack; windows and histories stay consistent through a Collector and a replay buffer."""

from __future__ import annotations

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import check_env_specs

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import Cell, GridWorld, make_product_env, paper_gridworld
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.transforms import AutomatonHistory, LabelHistory, LDGBAProduct, ObservationWindow

STATE_KEYS = ("observation_window", "q_history", "q", "action_mask")


def task1() -> LDGBA:
    """(GF a | GF b) & G !c over (a, b, c): q0 jumps to q1 (GF a) or q2 (GF b); c leads to the sink q3."""
    labels = torch.arange(8)
    a, b, c = labels & 1, (labels >> 1) & 1, (labels >> 2) & 1
    sink = torch.full((8,), 3)
    delta = torch.stack(
        [torch.where(c == 1, sink, 0), torch.where(c == 1, sink, 1), torch.where(c == 1, sink, 2), sink]
    )
    marks = torch.stack([torch.zeros(8, dtype=torch.long), a * (1 - c), b * (1 - c), torch.zeros(8, dtype=torch.long)])
    return LDGBA(["a", "b", "c"], delta, marks, eps=[[1, 2], [], [], []])


def test_stack_and_specs():
    env = make_product_env(paper_gridworld("task"), task1(), num_envs=4, max_steps=50, seed=0)
    check_env_specs(env)
    transforms = list(env.transform)
    assert [type(t) for t in transforms] == [LDGBAProduct, ObservationWindow, AutomatonHistory]
    td = env.reset()
    assert td["observation_window"].shape == (4, 5, 20) and td["q_history"].shape == (4, 3)
    assert env.action_spec.space.n == 4 + 2
    actor = make_q_actor("dual_lstm", env)  # the paper's network, sized from the specs
    assert env.rollout(5, actor, break_when_any_done=False)["action"].shape == (4, 5)


def test_history_kinds_and_options():
    model = paper_gridworld("task")
    env = make_product_env(
        model, task1(), num_envs=2, history="label", history_size=4, obs_window=2, epsilon="random", epsilon_prob=0.2
    )
    assert isinstance(env.transform[-1], LabelHistory) and env.transform[-1].size == 4
    assert env.action_spec.space.n == 4 and env.transform[0].epsilon_prob == 0.2
    assert env.reset()["observation_window"].shape == (2, 2, 20)
    actor = make_q_actor("dual_lstm", env)  # label vocabulary 2**3 and padding -1 read from the spec
    assert actor(env.reset())["action"].shape == (2,)
    env = make_product_env(model, task1(), num_envs=2, history=None, reward_mode="accepting", padding="constant")
    assert len(env.transform) == 2 and "visited" not in env.observation_spec.keys()
    two_sets = make_product_env(model, "GF(a & F b) & G !c", num_envs=2)  # frontier by default
    assert "visited" in two_sets.observation_spec.keys()


def test_formula_task():
    model = paper_gridworld("task")
    env = make_product_env(model, model.metadata["paper"].formula, num_envs=2, seed=0)
    assert env.transform[0].ldgba.aps == model.aps
    check_env_specs(env)


def test_gridworld_or_its_model():
    legend = {"a": Cell("a"), "b": Cell("b"), "c": Cell("c", trap=True)}
    world = GridWorld("a . b\n. c .", legend, start=(1, 0))
    from_world = make_product_env(world, "GF(a & F b) & G !c", num_envs=3, seed=0)
    from_model = make_product_env(world.model, "GF(a & F b) & G !c", num_envs=3, seed=0)
    check_env_specs(from_world)
    assert from_world.base_env.model is world.model
    assert torch.equal(from_world.reset()["observation_window"], from_model.reset()["observation_window"])


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"history": "both"}, ConfigError, "history='both' is not one of"),
        ({"history": None, "history_size": 4}, ConfigError, "history_size=4 given with history=None"),
        ({"obs_window": 0}, ConfigError, "ObservationWindow: size must be an integer >= 1"),
        ({"history_size": 0}, ConfigError, "AutomatonHistory: size must be an integer >= 1"),
        ({"reward_mode": "dense"}, ConfigError, "reward_mode='dense'"),
    ],
)
def test_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        make_product_env(paper_gridworld("task"), task1(), num_envs=2, **kwargs)


def test_bad_model_and_task():
    with pytest.raises(ConfigError, match="model must be a PLPOMDP or a GridWorld, got str"):
        make_product_env("task", task1(), num_envs=2)
    with pytest.raises(ConfigError, match="task must be an LTL formula string or an LDGBA, got int"):
        make_product_env(paper_gridworld("task"), 42, num_envs=2)


def test_collector_and_replay_buffer_windows_chain(masked_random_policy):
    # ε-jumps (held steps), traps and a short time limit: rows end at different steps (partial resets).
    num_envs, frames = 6, 6 * 20
    env = make_product_env(paper_gridworld("task"), task1(), num_envs=num_envs, max_steps=7, obs_window=3, seed=0)
    collector = Collector(
        env,
        masked_random_policy(1),
        frames_per_batch=frames,
        total_frames=3 * frames,
        auto_register_policy_transforms=False,
    )
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(3 * frames))
    batches = []
    for batch in collector:
        assert batch.shape == (num_envs, 20)
        batches.append(batch.clone())
        rb.extend(batch.reshape(-1))
    collector.shutdown()
    data = torch.cat(batches, dim=1)  # [N, 60]: each row is one env's stream across the three batches
    done = data["next", "done"].squeeze(-1)
    assert data["next", "epsilon_step"].any() and data["next", "terminated"].any() and data["next", "truncated"].any()
    # partial resets: on some step, some rows ended while others went on
    assert ((done.sum(0) > 0) & (done.sum(0) < num_envs)).any()
    for key in STATE_KEYS:
        same = (data["next", key][:, :-1] == data[key][:, 1:]).reshape(*done[:, :-1].shape, -1).all(-1)
        assert same[~done[:, :-1]].all(), key
    # after a reset the window starts over from the first observation, the history from q0
    after = data[:, 1:][done[:, :-1]]
    assert (after["observation_window"] == after["observation"][:, None]).all()
    assert (after["q_history"][:, :2] == -1).all()

    # the same through random replay samples: index i and i + 1 are consecutive steps of one env row
    sample, info = rb.sample(256, return_info=True)
    index = info["index"]
    t = index % 20
    storage = rb[:]
    has_next = (t < 19) & ~sample["next", "done"].squeeze(-1)
    following = storage[(index + 1).clamp(max=len(storage) - 1)]
    assert has_next.sum() > 100
    for key in STATE_KEYS:
        same = (sample["next", key] == following[key]).reshape(len(index), -1).all(-1)
        assert same[has_next].all(), key
