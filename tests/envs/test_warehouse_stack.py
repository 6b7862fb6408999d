"""make_warehouse_env: keys and specs, per-agent products on scripted runs, ε-steps and sinks per agent, the
message through collectors and replay buffers, the joint oracle through the stack, bad input."""

from __future__ import annotations

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import check_env_specs, step_mdp

from torchrl_ltl.automata import LDGBA, REWARD_MODES, product_tables
from torchrl_ltl.defaults import DEFAULT_REWARD_MODE
from torchrl_ltl.envs import WAREHOUSE_MAX_STEPS, Warehouse, make_warehouse_env, warehouse_automaton
from torchrl_ltl.errors import ConfigError, UnknownPropositionError
from torchrl_ltl.evaluation import JointOracle
from torchrl_ltl.transforms import PAD_ID

A = "agents"
UP, DOWN, RIGHT, LEFT, STAY = range(5)
SMALL = "a . b\n0 . 1"  # a top left, b top right; agent 0 starts below a, agent 1 below b
STATE_KEYS = ("q", "q_history", "partner_q_history", "observation_window", "action_mask")


def exact_world(grid: str = SMALL) -> Warehouse:
    return Warehouse(grid, move_success=1.0, observe_correct=1.0)


def g_not_a() -> LDGBA:
    """G !a over (a, b): every step that avoids a is accepting; perceiving a enters the sink q1."""
    return LDGBA(["a", "b"], [[0, 1, 0, 1], [1, 1, 1, 1]], [[1, 0, 1, 0], [0, 0, 0, 0]])


def picks_then_never_b() -> LDGBA:
    """GF a & G !b over (a, b): a is accepting (q0 -> q1 pays), perceiving b enters the sink q2."""
    return LDGBA(["a", "b"], [[0, 1, 2, 2], [0, 1, 2, 2], [2, 2, 2, 2]], [[0, 1, 0, 0], [0, 1, 0, 0], [0, 0, 0, 0]])


def jumps() -> LDGBA:
    """FG a | GF b over (a, b): q0 jumps to q1 (stay in a) or q2 (visit b forever)."""
    delta = [[0, 0, 0, 0], [3, 1, 3, 1], [2, 2, 2, 2], [3, 3, 3, 3]]
    marks = [[0, 0, 0, 0], [0, 1, 0, 1], [0, 0, 1, 1], [0, 0, 0, 0]]
    return LDGBA(["a", "b"], delta, marks, eps=[[1, 2], [], [], []])


def run(env, moves) -> list:
    """Steps a one-row env with per-agent moves; returns the ``"next"`` tensordict of every step."""
    td = env.reset()
    out = [td.clone()]
    for move in moves:
        td[A, "action"] = torch.tensor([move])
        td = env.step(td)
        out.append(td["next"].clone())
        td = step_mdp(td)
    return out


# --- keys and specs ----------------------------------------------------------------------------------------
def test_keys_specs_and_the_paper_defaults():
    env = make_warehouse_env(3, seed=0)
    check_env_specs(env)
    product = env.transform[0]
    assert product.reward_mode == DEFAULT_REWARD_MODE and product.ldgba.num_states == 2
    assert env.base_env.max_steps == WAREHOUSE_MAX_STEPS == 300
    # On the paper's two-state automaton every reward mode pays the same transitions (pick-up, delivery).
    rewards = [product_tables(product.ldgba, reward_mode=mode).reward for mode in REWARD_MODES]
    assert all(torch.equal(r, rewards[0]) for r in rewards) and rewards[0].tolist() == [[0, 10, 0, 10], [0, 0, 10, 10]]
    td = env.reset()
    shapes = {
        "observation_window": (3, 2, 5, 16),
        "q": (3, 2),
        "q_history": (3, 2, 3),
        "partner_q_history": (3, 2, 3),
        "action_mask": (3, 2, 5),
        "accepting": (3, 2, 1),
        "epsilon_step": (3, 2),
    }
    for key, shape in shapes.items():
        assert td[A, key].shape == shape, key
    assert td["done"].shape == (3, 1) and env.full_action_spec[A, "action"].space.n == 5
    assert "visited" not in env.observation_spec[A].keys()
    spot = make_warehouse_env(2, task="GF(a & F b)", reward_mode="frontier", obs_window=2, history_size=4, seed=0)
    check_env_specs(spot)
    td = spot.reset()
    assert td[A, "visited"].shape == (2, 2) and td[A, "q_history"].shape == (2, 2, 4)
    assert td[A, "observation_window"].shape == (2, 2, 2, 16)


# --- per-agent products ---------------------------------------------------------------------------------------
def test_each_agent_runs_its_own_automaton_on_its_own_labels():
    # Agent 0 picks up first and delivers first; agent 1 follows three steps later (noise-free world).
    moves = [
        (UP, STAY),
        (RIGHT, UP),
        (DOWN, LEFT),
        (STAY, LEFT),
        (RIGHT, STAY),
        (UP, STAY),
        (STAY, RIGHT),
        (DOWN, RIGHT),
    ]
    steps = run(make_warehouse_env(1, world=exact_world(), seed=0), moves)
    labels = [s[A, "label"][0].tolist() for s in steps]
    assert labels == [[0, 0], [1, 0], [0, 0], [0, 0], [0, 1], [0, 0], [2, 0], [0, 0], [0, 2]]
    q = [s[A, "q"][0].tolist() for s in steps]
    assert q == [[0, 0], [1, 0], [1, 0], [1, 0], [1, 1], [1, 1], [0, 1], [0, 1], [0, 0]]
    rewards = [s[A, "reward"][0, :, 0].tolist() for s in steps[1:]]
    assert rewards == [[10, 0], [0, 0], [0, 0], [0, 10], [0, 0], [10, 0], [0, 0], [0, 10]]
    own = [s[A, "q_history"][0].tolist() for s in steps]
    assert own[0] == [[PAD_ID, PAD_ID, 0]] * 2 and own[4] == [[PAD_ID, 0, 1]] * 2
    assert own[6] == [[0, 1, 0], [PAD_ID, 0, 1]] and own[8] == [[0, 1, 0]] * 2
    for s in steps:
        assert torch.equal(s[A, "partner_q_history"], s[A, "q_history"].flip(1))


def test_long_random_runs_match_a_per_agent_reference():
    """With noise: every agent's q and history follow its own labels, the message its partner's history."""
    env = make_warehouse_env(16, max_steps=None, world=Warehouse(SMALL), seed=1)
    delta = warehouse_automaton().to_tensors().delta
    g = torch.Generator().manual_seed(0)
    td = env.reset()
    q = td[A, "q"].clone()
    history = td[A, "q_history"].clone()
    labels_differ = 0
    for _ in range(100):
        td[A, "action"] = torch.randint(5, (16, 2), generator=g)
        nxt = env.step(td)["next"]
        labels = nxt[A, "label"]
        labels_differ += int((labels[:, 0] != labels[:, 1]).sum())
        expected = delta[q, labels]  # each agent's automaton on its own label, written out
        changed = expected != q
        history = torch.where(changed[..., None], torch.cat([history[..., 1:], expected[..., None]], -1), history)
        assert torch.equal(nxt[A, "q"], expected) and torch.equal(nxt[A, "q_history"], history)
        assert torch.equal(nxt[A, "partner_q_history"], history.flip(1))
        assert torch.equal(nxt[A, "reward"][..., 0], 10.0 * changed)  # every change of q is accepting
        assert (nxt[A, "state"][:, 0] != nxt[A, "state"][:, 1]).all()
        q = expected
        td = step_mdp(td.set("next", nxt))
    assert labels_differ > 50 and (history >= 0).all(-1).float().mean() > 0.5  # exercised, histories full


def test_epsilon_jumps_hold_only_the_agent_that_jumps():
    env = make_warehouse_env(1, task=jumps(), reward_mode="accepting", world=exact_world(), seed=0)
    check_env_specs(env)
    assert env.full_action_spec[A, "action"].space.n == 5 + 2
    td = env.reset()
    td[A, "action"] = torch.tensor([[5 + 1, UP]])  # agent 0 jumps to q2 (GF b); agent 1 moves up onto b
    nxt = env.step(td)["next"]
    assert nxt[A, "epsilon_step"].tolist() == [[True, False]] and nxt[A, "q"].tolist() == [[2, 0]]
    assert nxt[A, "state"][0, 0] == td[A, "state"][0, 0] and nxt[A, "state"][0, 1] != td[A, "state"][0, 1]
    assert torch.equal(nxt[A, "observation_window"][0, 0], td[A, "observation_window"][0, 0])  # frozen
    assert not torch.equal(nxt[A, "observation_window"][0, 1], td[A, "observation_window"][0, 1])
    assert nxt[A, "q_history"][0].tolist() == [[PAD_ID, 0, 2], [PAD_ID, PAD_ID, 0]]
    assert nxt[A, "action_mask"][0].tolist() == [[True] * 5 + [False] * 2, [True] * 7]


def test_random_epsilon_jumps_are_drawn_per_agent():
    torch.manual_seed(0)  # epsilon="random" draws from torch's global generator
    env = make_warehouse_env(200, task=jumps(), reward_mode="accepting", epsilon="random", epsilon_prob=1.0, seed=0)
    assert env.full_action_spec[A, "action"].space.n == 5  # the policy sees the moves only
    td = env.reset()
    td[A, "action"] = torch.full((200, 2), STAY)
    nxt = env.step(td)["next"]
    # From q0 each agent jumps for sure, to q1 (then the empty label: the dead state q3) or q2, on its own.
    q = nxt[A, "q"]
    assert set(q.unique().tolist()) == {2, 3} and not nxt[A, "epsilon_step"].any()
    pairs = set(map(tuple, q.tolist()))
    assert {(2, 3), (3, 2)} <= pairs and (q[:, 0] == 2).float().mean().item() == pytest.approx(0.5, abs=0.15)


def test_a_sink_of_either_agent_ends_the_shared_episode():
    env = make_warehouse_env(2, task=g_not_a(), reward_mode="accepting", world=exact_world(), seed=0)
    td = env.reset()
    td[A, "action"] = torch.tensor([[UP, STAY], [STAY, LEFT]])  # row 0: agent 0 steps onto a
    nxt = env.step(td)["next"]
    assert nxt[A, "q"].tolist() == [[1, 0], [0, 0]]
    assert nxt["terminated"].tolist() == [[True], [False]] and nxt["done"].tolist() == [[True], [False]]
    assert nxt[A, "reward"][..., 0].tolist() == [[0, 10], [10, 10]]


# --- the message, through collectors and replay buffers ------------------------------------------------------
def test_collector_and_replay_buffer_keep_histories_and_messages_consistent():
    # Sinks at random times and a short time limit: rows end at different steps (partial resets).
    torch.manual_seed(0)  # the collector's random policy draws from torch's global generator
    num_envs, frames = 6, 6 * 20
    env = make_warehouse_env(
        num_envs,
        task=picks_then_never_b(),
        reward_mode="accepting",
        obs_window=3,
        max_steps=9,
        world=Warehouse(SMALL),
        seed=0,
    )
    collector = Collector(
        env, None, frames_per_batch=frames, total_frames=3 * frames, auto_register_policy_transforms=False
    )
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(3 * frames))
    batches = []
    for batch in collector:
        batches.append(batch.clone())
        rb.extend(batch.reshape(-1))
    collector.shutdown()
    data = torch.cat(batches, dim=1)  # [N, 60]: each row one env's stream
    done = data["next", "done"].squeeze(-1)
    assert data["next", "terminated"].any() and data["next", "truncated"].any()
    assert ((done.sum(0) > 0) & (done.sum(0) < num_envs)).any()  # partial resets happened
    for prefix in ((), ("next",)):  # the message is the partner's history, always
        assert torch.equal(data[(*prefix, A, "partner_q_history")], data[(*prefix, A, "q_history")].flip(-2))
    for key in STATE_KEYS:
        same = (data["next", A, key][:, :-1] == data[A, key][:, 1:]).reshape(*done[:, :-1].shape, -1).all(-1)
        assert same[~done[:, :-1]].all(), key
    after = data[:, 1:][done[:, :-1]]  # first steps after a reset
    assert (after[A, "q_history"][..., :2] == PAD_ID).all()
    assert (after[A, "observation_window"] == after[A, "observation"][..., None, :]).all()

    sample, info = rb.sample(256, return_info=True)
    index = info["index"]
    storage = rb[:]
    has_next = (index % 20 < 19) & ~sample["next", "done"].squeeze(-1)
    following = storage[(index + 1).clamp(max=len(storage) - 1)]
    assert has_next.sum() > 100
    for prefix in ((), ("next",)):
        assert torch.equal(sample[(*prefix, A, "partner_q_history")], sample[(*prefix, A, "q_history")].flip(1))
    for key in STATE_KEYS:
        same = (sample["next", A, key] == following[A, key]).reshape(len(index), -1).all(-1)
        assert same[has_next].all(), key


# --- the joint oracle through the stack ---------------------------------------------------------------------
def test_the_joint_oracle_runs_through_the_stack_and_delivers_what_it_expects():
    oracle = JointOracle(gamma=0.9, tol=1e-3)  # the paper map and automaton, the redesign; few sweeps
    exact = oracle.expected(steps=300)
    episodes = 400
    env = make_warehouse_env(episodes, seed=0)
    policy = oracle.policy()
    td = env.reset()
    delivered = torch.zeros(episodes, 2)
    reward = torch.zeros(episodes, 2)
    collisions = 0
    for _ in range(300):
        nxt = env.step(policy(td))["next"]
        delivered += nxt[A, "label"] >> 1 & 1
        reward += nxt[A, "reward"][..., 0]
        collisions += int((nxt[A, "state"][:, 0] == nxt[A, "state"][:, 1]).sum())
        td = step_mdp(td.set("next", nxt))
    assert collisions == 0 and td["done"].all()  # 300 steps: every episode truncated at once
    for agent in (0, 1):
        bound = 5 * delivered[:, agent].std() / episodes**0.5
        assert abs(delivered[:, agent].mean() - exact["delivered"][agent]) < bound
        bound = 5 * reward[:, agent].std() / episodes**0.5
        assert abs(reward[:, agent].mean() - exact["reward"][agent]) < bound


def test_the_frontier_oracle_reads_the_visited_sets_of_the_stack():
    world = Warehouse(SMALL)
    spot = LDGBA.from_ltl("GF(a & F b)")
    oracle = JointOracle(world, spot, gamma=0.9, reward_mode="frontier")
    env = make_warehouse_env(300, task=spot, reward_mode="frontier", max_steps=30, world=world, seed=0)
    assert oracle.policy().in_keys[-1] == (A, "visited")
    data = env.rollout(30, oracle.policy(), break_when_any_done=False)
    returns = data["next", A, "reward"].sum((1, 2, 3))
    exact = oracle.expected(steps=30)["return_mean"]
    assert abs(returns.mean() - exact) < 5 * returns.std() / 300**0.5


# --- bad input ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"task": 42}, ConfigError, "task must be None .* got int"),
        ({"task": "GF c"}, UnknownPropositionError, "c"),
        ({"task": "GF(a & F b)", "reward_mode": "redesign"}, ConfigError, "reward_mode='redesign' never pays"),
        ({"reward_mode": "dense"}, ConfigError, "reward_mode='dense'"),
        ({"obs_window": 0}, ConfigError, "ObservationWindow: size must be an integer >= 1"),
        ({"history_size": 0}, ConfigError, "AutomatonHistory: size must be an integer >= 1"),
        ({"max_steps": 0}, ConfigError, "max_steps must be a positive int or None"),
        ({"world": "a . b"}, ConfigError, "world must be a Warehouse"),
        ({"epsilon_prob": 0.5}, ConfigError, "epsilon_prob=0.5 applies only to epsilon='random'"),
    ],
)
def test_bad_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        make_warehouse_env(2, seed=0, **kwargs)


def test_bad_batch():
    with pytest.raises(ConfigError, match="num_envs must be a positive int"):
        make_warehouse_env(0)
