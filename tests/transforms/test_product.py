"""LDGBAProduct: TorchRL's transform test set, product semantics on scripted and sampled traces, bad input."""

from __future__ import annotations

from functools import partial

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Categorical, Composite, LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer, Unbounded
from torchrl.envs import Compose, EnvBase, ParallelEnv, SerialEnv, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import PLPOMDPEnv, paper_gridworld
from torchrl_ltl.errors import ConfigError, NoParentEnvError, TooManyPropositionsError, UnknownPropositionError
from torchrl_ltl.transforms import LDGBAProduct

ABS = ("a", "b")


def _scripted(env: TransformedEnv, actions: list[int]) -> TensorDict:
    """Steps one-row env with the given actions; returns the stacked transitions."""
    td = env.reset()
    out = []
    for a in actions:
        td["action"] = torch.tensor([a])
        td = env.step(td)
        out.append(td.clone())
        td = step_mdp(td)
    return torch.stack(out)


@pytest.fixture
def product_env(world_env, eps_task):
    """``product_env(num_envs=3, **kwargs)``: the label world times FG a | GF b (with ε-jumps)."""

    def make(num_envs: int = 3, **kwargs) -> TransformedEnv:
        return TransformedEnv(world_env(num_envs), LDGBAProduct(eps_task(), **kwargs))

    return make


class TestTransformSet:
    """TorchRL's transform test template (``TransformBase`` in TorchRL's own tests)."""

    @pytest.mark.parametrize("epsilon", ["action", "random"])
    def test_single_trans_env_check(self, epsilon, product_env):
        check_env_specs(product_env(epsilon=epsilon))
        check_env_specs(product_env(reward_mode="frontier"))

    def test_serial_trans_env_check(self, product_env):
        check_env_specs(SerialEnv(2, partial(product_env, 2)))

    def test_parallel_trans_env_check(self, product_env):
        env = ParallelEnv(2, partial(product_env, 2), mp_start_method="fork")
        try:
            check_env_specs(env)
        finally:
            env.close()

    def test_trans_serial_env_check(self, eps_task, world_env):
        env = TransformedEnv(SerialEnv(2, partial(world_env, 2)), LDGBAProduct(eps_task(), aps=ABS))
        check_env_specs(env)
        assert env.action_spec.space.n == 6
        # Without aps=, the names come from a worker built from the batched env's factory.
        reordered = TransformedEnv(SerialEnv(2, partial(world_env, 2, aps=("b", "a"))), LDGBAProduct(eps_task()))
        assert reordered.transform.__dict__["_t"] is None
        reordered.reset()
        assert reordered.transform.__dict__["_t"].labels.tolist() == [0, 2, 1, 3]

    def test_trans_parallel_env_check(self, eps_task, world_env):
        env = TransformedEnv(
            ParallelEnv(2, partial(world_env, 2), mp_start_method="fork"), LDGBAProduct(eps_task(), aps=ABS)
        )
        try:
            check_env_specs(env)
            td = env.reset()  # batch [2 workers, 2 rows]
            td["action"] = torch.tensor([[4, 5], [0, 3]])  # two ε-jumps, two moves
            out = env.step(td)["next"]
            assert out["q"].tolist() == [[1, 2], [0, 0]]
            assert (out["state"][0] == td["state"][0]).all() and out["state"][1].tolist() == [0, 3]
        finally:
            env.close()

    @pytest.mark.parametrize("batch", [[3], [2, 3]])
    def test_transform_no_env(self, batch, eps_task):
        product = LDGBAProduct(eps_task(), aps=ABS, num_actions=4)
        self._check_offline(product, product, batch)

    def test_transform_compose(self, eps_task):
        product = LDGBAProduct(eps_task(), aps=ABS, num_actions=4)
        self._check_offline(Compose(product), product, [3])

    @staticmethod
    def _check_offline(transform, product, batch):
        reset = TensorDict({"label": torch.zeros(batch, dtype=torch.long)}, batch)
        td = transform._reset(TensorDict({}, batch), reset)
        assert (td["q"] == 0).all() and td["action_mask"].shape == (*batch, 6)
        td["action"] = torch.full(batch, 5)  # ε-jump 1: q0 -> q2
        td = product._inv_call(td)
        assert td["hold"].all() and (td["action"] == 0).all()
        nxt = TensorDict({"label": torch.full(batch, 2), "reward": torch.zeros(*batch, 1)}, batch)
        nxt.update({k: torch.zeros(*batch, 1, dtype=torch.bool) for k in ("done", "terminated")})
        nxt = transform._step(td, nxt)
        assert (nxt["q"] == 2).all() and nxt["epsilon_step"].all() and (nxt["reward"] == 0).all()
        td = step_mdp(td.set("next", nxt))
        td["action"] = torch.full(batch, 1)  # a move; the world reads {b} (label 2) in q2: accepting
        td = product._inv_call(td)
        nxt = transform._step(td, nxt.clone().set("label", torch.full(batch, 2)))
        assert (nxt["q"] == 2).all() and nxt["accepting"].all() and (nxt["reward"] == 10).all()
        assert not nxt["epsilon_step"].any()

    def test_transform_env(self, product_env):
        env = product_env(2)
        td = env.reset()
        assert td["q"].tolist() == [0, 0] and td["action_mask"].all()
        assert not td["accepting"].any() and not td["epsilon_step"].any()
        td["action"] = torch.tensor([4, 2])  # jump to q1; move to the {b} state
        td = env.step(td)
        assert td["next", "q"].tolist() == [1, 0]
        assert td["next", "action_mask"].tolist() == [[True] * 4 + [False, False], [True] * 6]
        assert td["next", "state"].tolist() == [0, 2] and td["next", "epsilon_step"].tolist() == [True, False]
        assert "hold" not in env.state_spec.keys()

    def test_transform_model(self, eps_task):
        product = LDGBAProduct(eps_task(), aps=ABS, num_actions=4)
        model = nn.Sequential(
            product, TensorDictModule(lambda m: m.float().sum(-1, keepdim=True), ["action_mask"], ["n"])
        )
        out = model(TensorDict({"label": torch.zeros(3, dtype=torch.long)}, [3]))
        assert out["q"].tolist() == [0, 0, 0] and out["n"].squeeze(-1).tolist() == [6.0] * 3

    @pytest.mark.parametrize("rbclass", [ReplayBuffer, TensorDictReplayBuffer])
    def test_transform_rb(self, rbclass, product_env):
        # Stored without the product's next outputs, a sample gets them back from q, the action and the label.
        env = product_env(4)
        data = env.rollout(12, lambda td: td.set("action", torch.randint(6, (4,))), break_when_any_done=False)
        data = data.reshape(-1)
        keys = [("next", k) for k in ("q", "action_mask", "accepting", "epsilon_step")]
        rb = rbclass(storage=LazyTensorStorage(len(data)))
        stored = data.exclude(*keys)
        stored["next", "reward"] = torch.zeros_like(stored["next", "reward"])  # the world's reward is 0 here
        rb.extend(stored)
        rb.append_transform(LDGBAProduct(env.transform.ldgba, aps=ABS, num_actions=4))
        sample, info = rb.sample(16, return_info=True)
        for key in [*keys, ("next", "reward")]:
            assert torch.equal(sample[key], data[key][info["index"]]), key

    def test_transform_inverse(self, eps_task):
        product = LDGBAProduct(eps_task(), aps=ABS, num_actions=4)
        td = TensorDict({"action": torch.tensor([0, 3, 4, 5])}, [4])
        out = product.inv(td)
        assert out["action"].tolist() == [0, 3, 0, 0] and out["hold"].tolist() == [False, False, True, True]
        assert td["action"].tolist() == [0, 3, 4, 5] and "hold" not in td.keys()  # the input is untouched
        no_eps = LDGBAProduct(eps_task(), aps=ABS, num_actions=4, epsilon="random")
        assert no_eps.inv(td)["action"].tolist() == [0, 3, 4, 5] and "hold" not in no_eps.inv(td).keys()


class TestSemantics:
    def test_q_follows_delta_on_sampled_labels(self, automata, masked_random_policy):
        # Dynamic labels (several per cell) and a world whose proposition order differs from the task's.
        world = paper_gridworld("task_dynamic")
        task = automata["task2"]()
        reordered = LDGBA(["c", "a", "b"], *_permute(task, ["c", "a", "b"]))
        for automaton in (task, reordered):
            env = TransformedEnv(PLPOMDPEnv(world, num_envs=64, seed=1), LDGBAProduct(automaton))
            data = env.rollout(40, masked_random_policy(0), break_when_any_done=False)
            delta = automaton.to_tensors().delta
            label = _project(data["next", "label"], world.aps, automaton.aps)
            expected = delta[data["q"], label]
            assert (data["next", "q"] == expected).all()
            first = _project(data["label"][:, 0], world.aps, automaton.aps)
            assert (data["q"][:, 0] == delta[automaton.initial, first]).all()
            assert (data["next", "terminated"] == (data["next", "q"] == automaton.sink)[..., None]).all()

    def test_epsilon_step_holds_world_and_changes_q(self, eps_task, world_env):
        env = TransformedEnv(world_env(1, max_steps=2), LDGBAProduct(eps_task()))
        data = _scripted(env, [1, 5, 2])  # move to {a}; ε-jump to q2; move to {b}
        assert data["next", "q"].squeeze(-1).tolist() == [0, 2, 2]
        assert data["next", "epsilon_step"].squeeze(-1).tolist() == [False, True, False]
        held = data[1]
        for key in ("state", "observation", "observation_index", "label"):
            assert (held["next", key] == held[key]).all()
        assert held["next", "reward"].item() == 0.0 and not held["next", "accepting"].item()
        # the ε-step did not use up the clock: max_steps=2 moves, truncated after the third env step only
        assert data["next", "truncated"].squeeze().tolist() == [False, False, True]

    def test_masked_epsilon_is_a_self_loop(self, eps_task, world_env):
        env = TransformedEnv(world_env(1), LDGBAProduct(eps_task()))
        data = _scripted(env, [1, 4, 4, 5])  # jump to q1, then two masked ε actions (q1 has no jump)
        assert data["next", "q"].squeeze(-1).tolist() == [0, 1, 1, 1]
        assert data["next", "epsilon_step"].squeeze(-1).tolist() == [False, True, True, True]
        assert data["next", "action_mask"][1:, 0].tolist() == [[True] * 4 + [False, False]] * 3
        assert (data["next", "state"] == 1).all() and (data["next", "reward"] == 0).all()

    def test_masks_follow_eps_table(self, automata, masked_random_policy, eps_task, world_env):
        env = TransformedEnv(world_env(32, max_steps=8), LDGBAProduct(eps_task()))
        data = env.rollout(20, masked_random_policy(3), break_when_any_done=False)
        eps = eps_task().to_tensors().eps
        for key in ("action_mask", ("next", "action_mask")):
            q = data[key[:-1] + ("q",)] if isinstance(key, tuple) else data["q"]
            assert (data[key][..., :4]).all() and (data[key][..., 4:] == (eps[q] >= 0)).all()
        assert (data["action"] >= 4).any() and (data["q"] > 0).any()  # the random policy did jump

    @pytest.mark.parametrize(
        ("mode", "trace", "rewards"),
        [
            # self-loop task: q0 --b--> q0 accepting self-loop; q0 --a--> q1 accepting; q1 --*--> q0.
            ("accepting", [2, 1, 0, 2, 3], [10, 10, 0, 10, 10]),
            ("redesign", [2, 1, 0, 2, 3], [0, 10, 0, 0, 10]),
        ],
    )
    def test_reward_modes_on_traces(self, automata, make_label_world, mode, trace, rewards):
        env = TransformedEnv(
            PLPOMDPEnv(make_label_world(), seed=0), LDGBAProduct(automata["self_loop"](), reward_mode=mode)
        )
        data = _scripted(env, trace)
        assert data["next", "reward"].flatten().tolist() == rewards
        assert data["next", "accepting"].flatten().tolist() == [True, True, False, True, True]

    def test_frontier_reward_on_a_trace(self, automata, make_label_world):
        env = TransformedEnv(
            PLPOMDPEnv(make_label_world(), seed=0), LDGBAProduct(automata["gf_a_gf_b"](), reward_mode="frontier")
        )
        trace = [1, 1, 0, 2, 2, 1, 3, 3, 2]  # {a} {a} {} {b} {b} {a} {a,b} {a,b} {b}
        data = _scripted(env, trace)
        # a opens set 0; a again: nothing new; b completes the round, which restarts with b counted, so b
        # again pays nothing; a completes that round; {a,b} is in every set: it pays and restarts from
        # scratch, twice; b opens a round.
        assert data["next", "reward"].flatten().tolist() == [10, 0, 0, 10, 0, 10, 10, 10, 10]
        assert data["next", "visited"].flatten().tolist() == [1, 1, 1, 2, 2, 1, 0, 0, 2]
        assert data["visited"][0].item() == 0
        accepting = LDGBAProduct(automata["gf_a_gf_b"](), reward_mode="accepting")
        env = TransformedEnv(PLPOMDPEnv(make_label_world(), seed=0), accepting)
        assert _scripted(env, trace)["next", "reward"].flatten().tolist() == [10, 10, 0, 10, 10, 10, 10, 10, 10]
        assert "visited" not in env.observation_spec.keys()

    def test_reward_is_added_to_the_world_reward(self, automata):
        world = paper_gridworld("task", rewards={"b": 1.0})
        env = TransformedEnv(PLPOMDPEnv(world, num_envs=256, seed=0), LDGBAProduct(automata["task2"](), reward=5.0))
        base = TransformedEnv(PLPOMDPEnv(world, num_envs=256, seed=0), LDGBAProduct(automata["task2"](), reward=0.0))
        policy = lambda td: td.set("action", torch.full((256,), 3))  # noqa: E731  always "right"
        with_task, world_only = env.rollout(30, policy), base.rollout(30, policy)
        assert world_only["next", "reward"].sum() > 0  # the world's own reward reached the product
        expected = world_only["next", "reward"] + 5.0 * with_task["next", "accepting"]
        assert torch.equal(with_task["next", "reward"], expected)

    @pytest.mark.parametrize("terminate", [True, False])
    def test_sink_terminates(self, automata, make_label_world, terminate):
        world = make_label_world(("a", "b", "c"))
        env = TransformedEnv(PLPOMDPEnv(world, seed=0), LDGBAProduct(automata["task2"](), terminate_on_sink=terminate))
        data = _scripted(env, [1, 4, 2])  # {a}: q1; {c}: sink; {b}: still the sink
        assert data["next", "q"].flatten().tolist() == [1, 2, 2]
        assert data["next", "terminated"].flatten().tolist() == [False, terminate, terminate]
        assert data["next", "done"].flatten().tolist() == [False, terminate, terminate]
        assert data["next", "reward"].flatten().tolist() == [10, 0, 0]

    def test_random_epsilon(self, eps_task, world_env):
        n = 4000
        torch.manual_seed(0)
        env = TransformedEnv(world_env(n), LDGBAProduct(eps_task(), epsilon="random", epsilon_prob=0.4))
        assert env.action_spec.space.n == 4 and env.observation_spec["action_mask"].shape == (n, 4)
        td = env.reset()
        td["action"] = torch.full((n,), 1)  # move to {a}: q1 stays in q1 on a, q2 stays in q2
        out = env.step(td)["next"]
        assert not out["epsilon_step"].any() and out["action_mask"].all()
        assert (out["state"] == 1).all()  # the world moved on every row, jump or not
        jumped = out["q"] != 0
        assert abs(jumped.float().mean().item() - 0.4) < 5 * (0.4 * 0.6 / n) ** 0.5
        share_q2 = (out["q"][jumped] == 2).float().mean().item()
        assert abs(share_q2 - 0.5) < 5 * (0.25 / jumped.sum().item()) ** 0.5
        assert set(out["q"].unique().tolist()) == {0, 1, 2}
        # reward on the jump step: q2 reading {a} is not accepting, q1 reading {a} is
        assert torch.equal(out["reward"].squeeze(-1), 10.0 * (out["q"] == 1))
        for prob, expected in ((0.0, {0}), (1.0, {1, 2})):
            env = TransformedEnv(world_env(64), LDGBAProduct(eps_task(), epsilon="random", epsilon_prob=prob))
            td = env.reset().set("action", torch.full((64,), 1))
            assert set(env.step(td)["next", "q"].unique().tolist()) == expected

    def test_partial_reset_keeps_other_rows(self, product_env):
        env = product_env(4)
        td = env.reset()
        td["action"] = torch.tensor([4, 5, 1, 2])
        td = step_mdp(env.step(td))
        before = td["q"].clone()
        td["_reset"] = torch.tensor([True, False, True, False])[:, None]
        reset = env.reset(td)
        assert reset["q"].tolist() == [0, before[1].item(), 0, before[3].item()]
        assert reset["action_mask"][1, 4:].tolist() == [False, False]


def _permute(task: LDGBA, order: list[str]):
    """``(delta, marks)`` of ``task`` over the propositions in ``order``."""
    t = task.to_tensors()
    labels = torch.arange(2 ** len(order))
    original = _project(labels, order, task.aps)
    return t.delta[:, original], t.marks[:, original]


def _project(labels: torch.Tensor, from_aps, to_aps) -> torch.Tensor:
    """Label bitmasks re-indexed by name, written out bit by bit (independent of LabelProjection)."""
    out = torch.zeros_like(labels)
    for j, p in enumerate(to_aps):
        out |= ((labels >> list(from_aps).index(p)) & 1) << j
    return out


class _NoHoldEnv(EnvBase):
    """A labelled env without a "hold" input (and optionally a one-hot action)."""

    def __init__(self, one_hot: bool = False) -> None:
        super().__init__(batch_size=torch.Size([2]))
        self.aps = ABS
        self.observation_spec = Composite(label=Categorical(4, shape=(2,)), shape=(2,))
        if one_hot:
            from torchrl.data import OneHot

            self.action_spec = OneHot(4, shape=(2, 4))
        else:
            self.action_spec = Categorical(4, shape=(2,))
        self.reward_spec = Unbounded(shape=(2, 1))
        self.done_spec = Composite(
            {k: Categorical(2, shape=(2, 1), dtype=torch.bool) for k in ("done", "terminated")}, shape=(2,)
        )

    def _reset(self, tensordict=None, **kwargs):
        return TensorDict({"label": torch.zeros(2, dtype=torch.long)}, [2])

    def _step(self, tensordict):
        out = TensorDict({"label": torch.zeros(2, dtype=torch.long), "reward": torch.zeros(2, 1)}, [2])
        return out.update({k: torch.zeros(2, 1, dtype=torch.bool) for k in ("done", "terminated")})

    def _set_seed(self, seed):
        pass


class TestBadInput:
    def test_unknown_proposition(self, world_env):
        task = LDGBA(["a", "z"], [[0, 0, 0, 0]], [[0, 1, 0, 1]])
        with pytest.raises(UnknownPropositionError, match=r"\['z'\]"):
            TransformedEnv(world_env(), LDGBAProduct(task)).reset()
        with pytest.raises(UnknownPropositionError, match=r"\['z'\]"):
            LDGBAProduct(task, aps=ABS)

    def test_too_many_propositions(self):
        class Wide(LDGBA):
            @property
            def aps(self):
                return tuple(f"p{i}" for i in range(17))

        wide = Wide(["a"], [[0, 0]], [[0, 1]])
        with pytest.raises(TooManyPropositionsError, match="17 propositions"):
            LDGBAProduct(wide)

    @pytest.mark.parametrize(
        ("kwargs", "match"),
        [
            ({"reward_mode": "sparse"}, "reward_mode='sparse'"),
            ({"epsilon": "sometimes"}, "epsilon='sometimes'"),
            ({"epsilon_prob": 0.1}, "epsilon_prob=0.1 applies only to epsilon='random'"),
            ({"epsilon": "random", "epsilon_prob": 1.5}, "epsilon_prob must be a probability"),
            ({"reward": float("nan")}, "reward must be a finite number"),
            ({"terminate_on_sink": "yes"}, "terminate_on_sink must be a bool"),
            ({"num_actions": 0}, "num_actions must be an integer >= 1"),
        ],
    )
    def test_bad_arguments(self, kwargs, match, eps_task):
        with pytest.raises(ConfigError, match=match):
            LDGBAProduct(eps_task(), **kwargs)

    def test_not_an_ldgba(self):
        with pytest.raises(ConfigError, match="must be an LDGBA, got str"):
            LDGBAProduct("GF a")

    def test_out_of_range_action(self, product_env):
        env = product_env(2)
        td = env.reset().set("action", torch.tensor([6, 0]))
        with pytest.raises(ConfigError, match=r"actions \[6\] are out of range.*ids 0..5"):
            env.step(td)

    def test_env_mismatch(self, eps_task, world_env):
        with pytest.raises(ConfigError, match="num_actions=3 but the env has 4 actions"):
            TransformedEnv(world_env(), LDGBAProduct(eps_task(), num_actions=3)).reset()
        with pytest.raises(ConfigError, match="needs an env that accepts a 'hold' input"):
            TransformedEnv(_NoHoldEnv(), LDGBAProduct(eps_task())).reset()
        check_env_specs(TransformedEnv(_NoHoldEnv(), LDGBAProduct(eps_task(), epsilon="random")))
        with pytest.raises(ConfigError, match="must have a Categorical spec"):
            TransformedEnv(_NoHoldEnv(one_hot=True), LDGBAProduct(eps_task(), epsilon="random")).reset()
        with pytest.raises(ConfigError, match="has no 'lbl'"):
            TransformedEnv(world_env(), LDGBAProduct(eps_task(), label_key="lbl")).reset()
        nameless = _NoHoldEnv()
        del nameless.aps
        with pytest.raises(
            ConfigError, match="cannot read the proposition names of 'label' from _NoHoldEnv; put a Labeller"
        ):
            TransformedEnv(nameless, LDGBAProduct(eps_task(), epsilon="random")).reset()
        with pytest.raises(NoParentEnvError, match="not attached to an env"):
            LDGBAProduct(eps_task())._reset(TensorDict(), TensorDict({"label": torch.zeros(1, dtype=torch.long)}, [1]))
