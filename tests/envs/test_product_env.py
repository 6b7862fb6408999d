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
        ({"window_of": "features"}, ConfigError, "window_of='features' is not one of"),
        ({"window_of": "observation_index", "padding": "constant"}, ConfigError, "pads with the first observation"),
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


@pytest.mark.parametrize("task", ["task1", "task2"])
def test_window_of_observation_ids_holds_the_ids_of_the_feature_window(task):
    """Same seed, same actions (ε-jumps and resets included): the id window's features are the float window, and
    every other entry is the same, at the root and in ("next", ...), step after step."""
    from torchrl_ltl.automata import authors_automaton

    world = paper_gridworld("task")
    make = lambda window_of: make_product_env(  # noqa: E731
        world, authors_automaton(task), num_envs=16, max_steps=7, obs_window=4, window_of=window_of, seed=3
    )
    floats, ids = make("observation"), make("observation_index")
    assert ids.full_observation_spec["observation_index_window"].shape == (16, 4)
    assert "observation_window" not in ids.full_observation_spec.keys()
    n = int(floats.full_action_spec["action"].space.n)
    g = torch.Generator().manual_seed(0)
    a, b = floats.reset(), ids.reset()
    ended = 0
    for _ in range(30):
        a["action"] = b["action"] = torch.randint(n, (16,), generator=g)
        out_a, a = floats.step_and_maybe_reset(a)
        out_b, b = ids.step_and_maybe_reset(b)
        ended += int(out_a["next", "done"].sum())
        for x, y in ((out_a, out_b), (out_a["next"], out_b["next"]), (a, b)):
            assert torch.equal(world.features[y["observation_index_window"]], x["observation_window"])
            x, y = x.exclude("observation_window", "next"), y.exclude("observation_index_window", "next")
            assert set(x.keys(True, True)) == set(y.keys(True, True))
            for key in x.keys(True, True):
                assert torch.equal(x[key], y[key]), key
    assert ended > 16


def test_actor_on_a_window_of_observation_ids_sees_the_features():
    from torchrl_ltl.modules import FeatureLookup

    world = paper_gridworld("task")
    floats = make_product_env(world, task1(), num_envs=8, seed=1)
    ids = make_product_env(world, task1(), num_envs=8, window_of="observation_index", seed=1)
    id_actor = make_q_actor("dual_lstm", ids, observation_features=world.features)
    float_actor = make_q_actor("dual_lstm", floats)
    lookup = next(m for m in id_actor.modules() if isinstance(m, FeatureLookup))
    assert lookup.features.shape == world.features.shape and "features" not in str(id_actor.state_dict().keys())
    float_actor.load_state_dict({k.replace(".module.net.", ".module."): v for k, v in id_actor.state_dict().items()})
    a, b = floats.reset(), ids.reset()
    assert torch.equal(float_actor(a)["action_value"], id_actor(b)["action_value"])
    with pytest.raises(ConfigError, match="pass observation_features=model.features"):
        make_q_actor("dual_lstm", ids, observation_key="observation_index_window")
    with pytest.raises(ConfigError, match="must be a window of observation ids"):
        make_q_actor("dual_lstm", floats, observation_key="observation_window", observation_features=world.features)
    with pytest.raises(ConfigError, match="observation_features has 3 rows"):
        make_q_actor("dual_lstm", ids, observation_features=torch.eye(3))
    with pytest.raises(ConfigError, match=r"must be the world's \[num_observations, F\] feature table"):
        make_q_actor("dual_lstm", ids, observation_features=torch.zeros(3))
    with pytest.raises(ConfigError, match=r"float \[num_observations, F\] table \(model.features\), got torch.int64"):
        FeatureLookup(torch.zeros(3, 2, dtype=torch.long), lookup.net)


def test_dqn_learns_from_replayed_windows_of_observation_ids():
    """Collector, replay buffer and DQNLoss on the id window: the buffer stores long [W] windows, the loss looks the
    features up for both the root and the next window, and the update changes the weights."""
    from tensordict.nn import TensorDictSequential
    from torchrl.objectives import DQNLoss
    from torchrl.objectives.utils import ValueEstimators

    from torchrl_ltl.modules import make_egreedy_module

    world = paper_gridworld("task")
    env = make_product_env(world, task1(), num_envs=4, max_steps=7, window_of="observation_index", seed=2)
    actor = make_q_actor("dual_lstm", env, observation_features=world.features)
    policy = TensorDictSequential(actor, make_egreedy_module(actor, eps_init=1.0, eps_end=1.0))
    collector = Collector(env, policy, frames_per_batch=64, total_frames=64, auto_register_policy_transforms=False)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(64))
    for batch in collector:
        rb.extend(batch.reshape(-1))
    collector.shutdown()
    sample = rb.sample(32)
    window = sample["next", "observation_index_window"]
    assert window.dtype == torch.long and window.shape == (32, 5)
    loss = DQNLoss(actor, action_space="categorical", delay_value=True)
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.99)
    before = [p.detach().clone() for p in actor.parameters()]
    value = loss(sample)["loss"]
    assert torch.isfinite(value)
    value.backward()
    torch.optim.SGD(actor.parameters(), lr=0.1).step()
    assert any(not torch.equal(a, p) for a, p in zip(before, actor.parameters(), strict=True))
