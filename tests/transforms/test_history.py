"""AutomatonHistory and LabelHistory: TorchRL's transform test set, FIFO contents on scripted traces, bad input."""

from __future__ import annotations

from functools import partial

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer
from torchrl.envs import Compose, ParallelEnv, SerialEnv, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.transforms import PAD_ID, AutomatonHistory, LabelHistory, LDGBAProduct, ObservationWindow

ABS = ("a", "b")
KINDS = {"q": AutomatonHistory, "label": LabelHistory}


def _scripted(env: TransformedEnv, actions: list[int], key: str) -> list[list[int]]:
    td = env.reset()
    out = [td[key][0].tolist()]
    for action in actions:
        td["action"] = torch.tensor([action])
        td = env.step(td)
        out.append(td["next", key][0].tolist())
        td = step_mdp(td)
    return out


@pytest.fixture
def gf_a_then_b(automata):
    return automata["gf_a_then_b"]


@pytest.fixture
def history_env(world_env, eps_task):
    """``history_env(kind, num_envs=3, aps=None, base=None)``: product with ε-jumps, then a history of size 3."""

    def make(kind: str, num_envs: int = 3, aps=None, base=None) -> TransformedEnv:
        base = world_env(num_envs) if base is None else base
        return TransformedEnv(base, Compose(LDGBAProduct(eps_task(), aps=aps), KINDS[kind](3)))

    return make


@pytest.mark.parametrize("kind", ["q", "label"])
class TestTransformSet:
    def test_single_trans_env_check(self, kind, history_env, world_env):
        check_env_specs(history_env(kind))
        if kind == "label":
            check_env_specs(TransformedEnv(world_env(), LabelHistory(2)))

    def test_serial_trans_env_check(self, kind, history_env):
        check_env_specs(SerialEnv(2, partial(history_env, kind, 2)))

    def test_parallel_trans_env_check(self, kind, history_env):
        env = ParallelEnv(2, partial(history_env, kind, 2), mp_start_method="fork")
        try:
            check_env_specs(env)
        finally:
            env.close()

    def test_trans_serial_env_check(self, kind, history_env, world_env):
        check_env_specs(history_env(kind, aps=ABS, base=SerialEnv(2, partial(world_env, 2))))

    def test_trans_parallel_env_check(self, kind, history_env, world_env):
        env = history_env(kind, aps=ABS, base=ParallelEnv(2, partial(world_env, 2), mp_start_method="fork"))
        try:
            check_env_specs(env)
            assert env.reset()[f"{kind}_history"].shape == (2, 2, 3)
        finally:
            env.close()

    @pytest.mark.parametrize("batch", [[], [3], [2, 3]])
    def test_transform_no_env(self, kind, batch):
        self._check_offline(KINDS[kind](3), kind, batch)

    def test_transform_compose(self, kind):
        self._check_offline(Compose(KINDS[kind](3)), kind, [3])

    @staticmethod
    def _check_offline(transform, kind, batch):
        values = [0, 2, 2, 0, 1, 3]
        td = transform._reset(TensorDict({}, batch), TensorDict({kind: torch.zeros(batch, dtype=torch.long)}, batch))
        for value in values[1:]:
            nxt = transform._step(td, TensorDict({kind: torch.full(batch, value)}, batch))
            td = step_mdp(td.set("next", nxt))
        history = td[f"{kind}_history"].reshape(-1, 3)
        # q: every change is kept (0 2 0 1 3 -> last three); labels: the empty label 0 is never appended
        expected = [0, 1, 3] if kind == "q" else [2, 1, 3]
        assert (history == torch.tensor(expected)).all()

    def test_transform_env(self, kind, history_env):
        env = history_env(kind, 1)
        key = f"{kind}_history"
        assert env.observation_spec[key] == Bounded(-1, 3, shape=(1, 3), dtype=torch.long)
        td = env.reset()
        assert td[key].tolist() == ([[-1, -1, 0]] if kind == "q" else [[-1, -1, -1]])
        td["action"] = torch.tensor([5])  # ε-jump to q2: q changes, the label does not
        out = env.step(td)["next"]
        assert out[key].tolist() == ([[-1, 0, 2]] if kind == "q" else [[-1, -1, -1]])

    def test_transform_model(self, kind):
        key = ("next", f"{kind}_history")
        actor = make_q_actor(
            "dual_lstm",
            feature_dim=4,
            num_actions=4,
            history="q",
            history_key=key,
            history_vocab=4,
            action_mask_key=None,
            observation_key="observation_window",
        )
        model = nn.Sequential(KINDS[kind](3), actor)
        td = TensorDict(
            {
                "observation_window": torch.rand(5, 2, 4),
                f"{kind}_history": torch.tensor([[-1, -1, 1]] * 5),
                ("next", kind): torch.tensor([1, 2, 3, 0, 1]),
            },
            [5],
        )
        out = model(td)
        assert out["action"].shape == (5,)
        expected = [[-1, -1, 1], [-1, 1, 2], [-1, 1, 3], [-1, 1, 0] if kind == "q" else [-1, -1, 1], [-1, -1, 1]]
        assert out[key].tolist() == expected

    @pytest.mark.parametrize("rbclass", [ReplayBuffer, TensorDictReplayBuffer])
    def test_transform_rb(self, kind, rbclass, history_env):
        env = history_env(kind, 4)
        data = env.rollout(12, lambda td: td.set("action", torch.randint(6, (4,))), break_when_any_done=False)
        data = data.reshape(-1)
        key = ("next", f"{kind}_history")
        rb = rbclass(storage=LazyTensorStorage(len(data)))
        rb.extend(data.exclude(key))
        rb.append_transform(KINDS[kind](3))
        sample, info = rb.sample(16, return_info=True)
        assert torch.equal(sample[key], data[key][info["index"]])

    def test_transform_inverse(self, kind):
        pytest.skip("The histories have no inverse: they only write outputs.")


class TestSemantics:
    def test_q_history_on_a_scripted_trace(self, gf_a_then_b, world_env):
        env = TransformedEnv(world_env(1, None), Compose(LDGBAProduct(gf_a_then_b()), AutomatonHistory(3)))
        # {a}: q1; {a}: stays; {b}: q0; {}: stays; {a,b}: q1; {b}: q0
        assert _scripted(env, [1, 1, 2, 0, 3, 2], "q_history") == [
            [-1, -1, 0],
            [-1, 0, 1],
            [-1, 0, 1],
            [0, 1, 0],
            [0, 1, 0],
            [1, 0, 1],
            [0, 1, 0],
        ]

    def test_epsilon_step_appends_the_new_q(self, history_env):
        env = history_env("q", 1)
        # ε to q1; {a} keeps q1; {} sends q1 to q3; masked ε (q3 has none): nothing changes
        assert _scripted(env, [4, 1, 0, 4], "q_history") == [[-1, -1, 0], [-1, 0, 1], [-1, 0, 1], [0, 1, 3], [0, 1, 3]]

    def test_label_history_on_a_scripted_trace(self, world_env):
        env = TransformedEnv(world_env(1, None), LabelHistory(3))
        # repeats and empty labels are not appended; a label seen before is appended again after another one
        assert _scripted(env, [1, 1, 0, 1, 2, 0, 2, 3, 1], "label_history") == [
            [-1, -1, -1],
            [-1, -1, 1],
            [-1, -1, 1],
            [-1, -1, 1],
            [-1, -1, 1],
            [-1, 1, 2],
            [-1, 1, 2],
            [-1, 1, 2],
            [1, 2, 3],
            [2, 3, 1],
        ]

    def test_label_history_starts_with_a_non_empty_first_label(self, world_env):
        env = TransformedEnv(world_env(1, initial=3), LabelHistory(2))  # starts in the {a, b} state
        assert env.reset()["label_history"].tolist() == [[PAD_ID, 3]]

    def test_partial_reset_keeps_other_rows(self, gf_a_then_b, world_env):
        env = TransformedEnv(world_env(2), Compose(LDGBAProduct(gf_a_then_b()), AutomatonHistory(3)))
        td = env.reset().set("action", torch.tensor([1, 1]))
        td = step_mdp(env.step(td))
        td["_reset"] = torch.tensor([[False], [True]])
        assert env.reset(td)["q_history"].tolist() == [[-1, 0, 1], [-1, -1, 0]]

    def test_make_q_actor_reads_vocab_and_padding_from_the_spec(self, eps_task, world_env):
        env = TransformedEnv(world_env(2), Compose(LDGBAProduct(eps_task()), ObservationWindow(2), AutomatonHistory(3)))
        actor = make_q_actor("dual_lstm", env)
        assert actor(env.reset())["action"].shape == (2,)
        assert actor.module[0].module.history_encoder.vocab_size == 4


class TestBadInput:
    @pytest.mark.parametrize("cls", [AutomatonHistory, LabelHistory])
    @pytest.mark.parametrize("size", [0, -2, 1.5, False])
    def test_bad_size(self, cls, size):
        with pytest.raises(ConfigError, match=f"{cls.__name__}: size must be an integer >= 1"):
            cls(size)

    def test_history_without_product(self, world_env):
        with pytest.raises(ConfigError, match="AutomatonHistory: the env.* has no 'q'.*put LDGBAProduct before"):
            TransformedEnv(world_env(), AutomatonHistory(3)).reset()

    def test_non_integer_source(self, world_env):
        env = TransformedEnv(world_env(), LabelHistory(3, in_key="observation"))
        with pytest.raises(ConfigError, match="'observation' must be an integer id"):
            env.reset()
        with pytest.raises(ConfigError, match="'observation' must be an integer id"):
            check_env_specs(env)

    def test_offline_without_next(self):
        with pytest.raises(ConfigError, match="LabelHistory: offline use needs a transition"):
            LabelHistory(3)(TensorDict({"label_history": torch.zeros(2, 3, dtype=torch.long)}, [2]))


def test_frontier_progress_enters_the_q_history():
    # Spot's GF(a & F b) & G !c: one state with two sets, so q alone never changes; the history records
    # q * 4 + visited, which tells the agent whether a or b is due.
    from torchrl_ltl.envs import make_product_env, paper_gridworld

    env = make_product_env(paper_gridworld("task"), "GF(a & F b) & G !c", num_envs=64, max_steps=600, seed=0)
    history = env.transform[-1]
    assert history.visited_key == "visited" and "visited_key='visited'" in repr(history)
    assert env.observation_spec["q_history"].space.high.max().item() == 2 * 4 - 1
    data = env.rollout(200, break_when_any_done=False)
    q, visited, hist = data["next", "q"], data["next", "visited"], data["next", "q_history"]
    assert torch.equal(hist[..., -1], q * 4 + visited)
    assert (hist[..., -1] != hist[:, :1, -1]).any()  # progress shows although q is constant
    assert ((q == 0) | (q == 1)).all()  # the one state and the sink
    # Without the frontier the history is plain q.
    env = make_product_env(paper_gridworld("task"), "GF(a & F b) & G !c", num_envs=2, reward_mode="accepting")
    assert env.transform[-1].visited_key is None
