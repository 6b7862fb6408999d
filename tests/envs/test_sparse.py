"""Sparse world models: the same map dense and sparse gives the same tables, episodes and oracle; large maps."""

from __future__ import annotations

import pickle

import pytest
import torch

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import PLPOMDP, Cell, GridWorld, PLPOMDPEnv, SparseTable, dynamic_events, make_product_env
from torchrl_ltl.envs._sampling import CategoricalTable, WorldSampler
from torchrl_ltl.errors import ConfigError, MalformedMapError, ProbabilityError, ShapeError
from torchrl_ltl.evaluation import Oracle

LEGEND = {
    "a": Cell("a"),
    "b": Cell("b"),
    "c": Cell("c", trap=True),
    **dynamic_events(["x", "y"]),
}
MAP = """
    a . . . B . x
    . B B . . . .
    . . c . B y .
    B . . . . . b
"""
ACTIONS = (("up", (-1, 0)), ("stay", (0, 0)), ("right", (0, 1)), ("down", (1, 0)), ("left", (0, -1)))
#: GF(a & F b) & G !c, written out: q0 waits for a, q1 for b, q2 is the sink; bits a=1, b=2, c=4.
TASK = LDGBA(
    ["a", "b", "c"],
    [[0, 1, 0, 1, 2, 2, 2, 2], [1, 1, 0, 0, 2, 2, 2, 2], [2] * 8],
    [[0, 1, 0, 1, 0, 0, 0, 0], [0, 0, 1, 1, 0, 0, 0, 0], [0] * 8],
)


def pair(**kwargs) -> tuple[GridWorld, GridWorld]:
    """The test map built dense and sparse with the same arguments."""
    kwargs = {"rewards": {"x": 0.5, "b": -1.0}, "actions": ACTIONS, "move_success": 0.8, **kwargs}
    return GridWorld(MAP, LEGEND, tables="dense", **kwargs), GridWorld(MAP, LEGEND, tables="sparse", **kwargs)


def open_map(n: int) -> str:
    """An ``n`` x ``n`` map: ``a`` top left, ``b`` bottom right, a trap ``c`` in the middle, a wall across."""
    rows = [["."] * n for _ in range(n)]
    for k in range(3):
        rows[k][k], rows[n - 1 - k][n - 1 - k], rows[n // 2][n // 2 + k] = "a", "b", "c"
    for c in range(n // 4, n // 2):
        rows[n // 3][c] = "B"
    return "\n".join("".join(row) for row in rows)


def tables_of(table: CategoricalTable) -> tuple[torch.Tensor, torch.Tensor]:
    return table._cdf, table._values


def test_sparse_table_is_canonical():
    index = torch.tensor([[[3, 1, 3, 0]], [[2, 2, 2, 2]]])
    probs = torch.tensor([[[0.25, 0.5, 0.25, 0.0]], [[0.5, 0.25, 0.25, 0.0]]])
    table = SparseTable(index, probs, 4)
    assert table.shape == (2, 1, 4) and table.width == 2
    assert table.index.tolist() == [[[1, 3]], [[2, 0]]]
    assert table.probs.tolist() == [[[0.5, 0.5]], [[1.0, 0.0]]]
    dense = table.to_dense()
    assert dense.tolist() == [[[0.0, 0.5, 0.0, 0.5]], [[0.0, 0.0, 1.0, 0.0]]]
    again = SparseTable.from_dense(dense)
    assert torch.equal(again.index, table.index) and torch.equal(again.probs, table.probs)
    assert pickle.loads(pickle.dumps(table)).index.tolist() == table.index.tolist()
    with pytest.raises(AttributeError, match="immutable"):
        table.probs = probs


def test_dense_and_sparse_maps_have_the_same_tables_bit_for_bit():
    dense, sparse = pair()
    assert not dense.model.is_sparse and sparse.model.is_sparse
    for name in ("sparse_transitions", "sparse_observations", "sparse_reset_observations"):
        a, b = getattr(dense.model, name)(), getattr(sparse.model, name)()
        assert torch.equal(a.index, b.index) and torch.equal(a.probs, b.probs), name
    assert torch.equal(sparse.model.transitions, dense.model.transitions)
    assert torch.equal(sparse.model.observations, dense.model.observations)
    assert torch.equal(sparse.model.rewards, dense.model.rewards)
    assert torch.equal(sparse.model.expected_rewards(), dense.model.expected_rewards())
    for name in ("initial", "features"):
        assert torch.equal(getattr(sparse.model, name), getattr(dense.model, name)), name
    for a, b in zip(dense.model.label_distribution(), sparse.model.label_distribution(), strict=True):
        assert torch.equal(a, b)
    assert list(sparse.model.state_names) == list(dense.model.state_names)
    samplers = WorldSampler(dense.model, "cpu"), WorldSampler(sparse.model, "cpu")
    for name in ("transitions", "observations", "reset_observations", "labels", "initial"):
        for a, b in zip(*(tables_of(getattr(s, name)) for s in samplers), strict=True):
            assert torch.equal(a, b), name


def test_dense_and_sparse_maps_give_the_same_episodes():
    dense, sparse = pair()
    envs = [PLPOMDPEnv(w.model, num_envs=16, max_steps=30, seed=3) for w in (dense, sparse)]
    tds = [env.reset() for env in envs]
    actions = torch.randint(len(ACTIONS), (40, 16), generator=torch.Generator().manual_seed(0))
    for step in range(40):
        for td in tds:
            td["action"] = actions[step]
        outs = [env.step(td)["next"] for env, td in zip(envs, tds, strict=True)]
        for key in ("state", "observation", "observation_index", "label", "reward", "truncated"):
            assert torch.equal(outs[0][key], outs[1][key]), (step, key)
        tds = [env.step_mdp(td.set("next", out)) for env, td, out in zip(envs, tds, outs, strict=True)]
        tds = [env.reset(td) if td["truncated"].any() else td for env, td in zip(envs, tds, strict=True)]
    assert bool((outs[0]["reward"] != 0).any())  # the world's rewards were drawn, not only zeros


def test_dense_and_sparse_maps_give_the_same_product_episodes():
    dense, sparse = pair(actions=ACTIONS[2:])
    envs = [make_product_env(w, TASK, num_envs=8, max_steps=20, seed=1) for w in (dense, sparse)]
    carries = [env.reset() for env in envs]
    actions = torch.randint(3, (30, 8), generator=torch.Generator().manual_seed(0))
    done = 0
    for t in range(30):
        outs = []
        for i, env in enumerate(envs):
            carries[i]["action"] = actions[t]
            out, carries[i] = env.step_and_maybe_reset(carries[i])
            outs.append(out)
        for key in ("state", "q", "observation_window", "q_history", "reward", "done"):
            assert torch.equal(outs[0]["next", key], outs[1]["next", key]), (t, key)
        done += int(outs[0]["next", "done"].sum())
    assert done > 0  # episodes ended (time limit or trap) and were reset alike


@pytest.mark.parametrize("reward_mode", ["frontier", "accepting"])
def test_dense_and_sparse_oracles_agree(reward_mode):
    dense, sparse = pair()
    oracles = [Oracle(w.model, TASK, gamma=0.9, reward_mode=reward_mode) for w in (dense, sparse)]
    # The successors are summed in another order (probability vs column order): equal to rounding.
    torch.testing.assert_close(oracles[1].values(), oracles[0].values(), rtol=0, atol=1e-9)
    assert abs(oracles[0].initial_value() - oracles[1].initial_value()) < 1e-9
    assert oracles[0].initial_value() > 0
    a, b = (o.expected(steps=20, actions=oracles[0].actions()) for o in oracles)
    assert a == pytest.approx(b, abs=1e-9)
    a, b = (o.rollout(episodes=64, steps=20, actions=oracles[0].actions()) for o in oracles)
    assert a["accepting_mean"] == pytest.approx(b["accepting_mean"], abs=1.0)


def test_auto_picks_sparse_tables_and_coordinates_on_large_maps():
    world = GridWorld(open_map(200), {"a": Cell("a"), "b": Cell("b"), "c": Cell("c", trap=True)})
    model = world.model
    assert world.tables == "sparse" and world.features == "coordinates" and model.is_sparse
    assert model.num_states == 200 * 200 - 50 and model.features.shape == (model.num_states, 2)
    assert model.features.min() == 0 and model.features.max() == 1
    assert model.sparse_transitions().width == 3 and model.sparse_observations().width == 9
    assert model.state_names[world.state((3, 4))] == "(3,4)" and len(model.state_names) == model.num_states
    with pytest.raises(ConfigError, match=r"stores transitions sparsely.*model.sparse_transitions\(\)"):
        _ = model.transitions
    with pytest.raises(ConfigError, match=r"sparse_observations\(\)"):
        _ = model.observations
    small = GridWorld(open_map(12), {"a": Cell("a"), "b": Cell("b"), "c": Cell("c", trap=True)})
    assert small.tables == "dense" and small.features == "onehot" and small.model.num_features == 24


def test_large_sparse_map_steps_along_its_tables():
    world = GridWorld(open_map(200), {"a": Cell("a"), "b": Cell("b"), "c": Cell("c", trap=True)})
    env = make_product_env(world, TASK, num_envs=256, max_steps=50, seed=0)
    table = world.model.sparse_transitions()
    carry = env.reset()
    generator = torch.Generator().manual_seed(0)
    for _ in range(20):
        carry["action"] = torch.randint(4, (256,), generator=generator)
        state, action = carry["state"], carry["action"]
        out, carry = env.step_and_maybe_reset(carry)
        moved = out["next", "state"]
        # Each move is one of the row's successors of positive probability.
        support = (table.index[state, action] == moved[:, None]) & (table.probs[state, action] > 0)
        assert bool(support.any(-1).all())
        assert out["next", "observation_window"].shape == (256, 5, 2)


def test_sparse_model_pickles_and_replaces():
    _, sparse = pair()
    model = pickle.loads(pickle.dumps(sparse.model))
    assert model.is_sparse and torch.equal(model.transitions, sparse.model.transitions)
    moved = model.replace(initial=torch.eye(model.num_states, dtype=torch.float64)[0])
    assert moved.is_sparse and moved.initial[0] == 1


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ConfigError, match=r"tables='csr' is not one of \['auto', 'dense', 'sparse'\]"):
        GridWorld(MAP, LEGEND, tables="csr")
    with pytest.raises(ConfigError, match=r"features='xy' is not one of"):
        GridWorld(MAP, LEGEND, features="xy")
    legend = {"a": Cell("a"), "b": Cell("b"), "c": Cell("c", trap=True)}
    with pytest.raises(MalformedMapError, match=r"200x200 map .* dense transition .* use tables='sparse'"):
        GridWorld(open_map(200), legend, tables="dense")
    with pytest.raises(MalformedMapError, match=r"one-hot features .* use features='coordinates'"):
        GridWorld(open_map(200), legend, features="onehot", max_table_bytes=2**20)
    dense, sparse = pair()
    T, omega = sparse.model.sparse_transitions(), sparse.model.sparse_observations()
    features = sparse.model.features
    with pytest.raises(ConfigError, match="a sparse model needs features"):
        PLPOMDP(T, omega, {}, sparse.model.initial, aps=())
    with pytest.raises(ShapeError, match=r"sparse model takes rewards as \[S=.*\].*got \[.*, 5, .*\]"):
        PLPOMDP(T, omega, {}, sparse.model.initial, features, aps=(), rewards=dense.model.rewards)
    with pytest.raises(ConfigError, match="both be dense tensors or both SparseTables"):
        PLPOMDP(T, dense.model.observations, {}, sparse.model.initial, features, aps=())
    with pytest.raises(ProbabilityError, match=r"transitions row \[s=0, a=0\] sums to 0.5"):
        PLPOMDP(SparseTable(T.index, T.probs * 0.5, T.shape[-1]), omega, {}, sparse.model.initial, features, aps=())
    with pytest.raises(ShapeError, match=r"index\[0, 1\] = 7 is not a column 0..4"):
        SparseTable([[0, 7]], [[0.5, 0.5]], 5)
    with pytest.raises(ProbabilityError, match="must be finite and >= 0"):
        SparseTable([[0, 1]], [[1.5, -0.5]], 5)
    with pytest.raises(ShapeError, match="integer columns"):
        SparseTable([[0.0, 1.0]], [[0.5, 0.5]], 5)
