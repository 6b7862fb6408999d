"""ObservationWindow: TorchRL's transform test set, FIFO contents on scripted traces, ε-steps, bad input."""

from __future__ import annotations

from functools import partial

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer
from torchrl.envs import Compose, ParallelEnv, SerialEnv, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.transforms import LDGBAProduct, ObservationWindow

ABS = ("a", "b")


def _states(window: torch.Tensor) -> list[int]:
    """The state ids of a one-row window of one-hot observations (-1 for a padding row)."""
    return [int(row.argmax()) if row.max() == 1 else -1 for row in window.reshape(-1, 4)]


@pytest.fixture
def window_env(world_env):
    """``window_env(num_envs=3, **window_kwargs)``: the label world with ObservationWindow(3)."""

    def make(num_envs: int = 3, **kwargs) -> TransformedEnv:
        return TransformedEnv(world_env(num_envs), ObservationWindow(3, **kwargs))

    return make


@pytest.fixture
def stack_env(world_env, eps_task):
    """``stack_env(num_envs=3)``: the label world, the product with ε-jumps, ObservationWindow(3)."""

    def make(num_envs: int = 3) -> TransformedEnv:
        return TransformedEnv(world_env(num_envs), Compose(LDGBAProduct(eps_task()), ObservationWindow(3)))

    return make


class TestTransformSet:
    @pytest.mark.parametrize("kwargs", [{}, {"padding": "constant", "padding_value": -1.0}])
    def test_single_trans_env_check(self, kwargs, stack_env, window_env):
        check_env_specs(window_env(**kwargs))
        check_env_specs(stack_env())

    def test_serial_trans_env_check(self, stack_env):
        check_env_specs(SerialEnv(2, partial(stack_env, 2)))

    def test_parallel_trans_env_check(self, stack_env):
        env = ParallelEnv(2, partial(stack_env, 2), mp_start_method="fork")
        try:
            check_env_specs(env)
        finally:
            env.close()

    def test_trans_serial_env_check(self, eps_task, world_env):
        check_env_specs(TransformedEnv(SerialEnv(2, partial(world_env, 2)), ObservationWindow(3)))
        transforms = Compose(LDGBAProduct(eps_task(), aps=ABS), ObservationWindow(3))
        check_env_specs(TransformedEnv(SerialEnv(2, partial(world_env, 2)), transforms))

    def test_trans_parallel_env_check(self, world_env):
        env = TransformedEnv(ParallelEnv(2, partial(world_env, 2), mp_start_method="fork"), ObservationWindow(3))
        try:
            check_env_specs(env)
            assert env.reset()["observation_window"].shape == (2, 2, 3, 4)
        finally:
            env.close()

    @pytest.mark.parametrize("batch", [[], [3], [2, 3]])
    def test_transform_no_env(self, batch):
        self._check_offline(ObservationWindow(3), batch)

    def test_transform_compose(self):
        self._check_offline(Compose(ObservationWindow(3)), [3])

    @staticmethod
    def _check_offline(transform, batch):
        obs = [torch.full((*batch, 2), float(i)) for i in range(5)]
        td = transform._reset(TensorDict({}, batch), TensorDict({"observation": obs[0]}, batch))
        assert td["observation_window"].shape == (*batch, 3, 2) and (td["observation_window"] == 0).all()
        for i in range(1, 5):
            held = torch.zeros(batch, dtype=torch.bool) if i != 3 else torch.ones(batch, dtype=torch.bool)
            nxt = transform._step(td, TensorDict({"observation": obs[i], "epsilon_step": held}, batch))
            td = step_mdp(td.set("next", nxt))
        # steps 1, 2, 4 moved; step 3 was an ε-step: the window holds (1, 2, 4)
        window = td["observation_window"].reshape(-1, 3, 2)[0, :, 0]
        assert window.tolist() == [1.0, 2.0, 4.0]

    def test_transform_env(self, window_env):
        env = window_env(2)
        td = env.reset()
        assert td["observation_window"].shape == (2, 3, 4)
        assert _states(td["observation_window"][0]) == [0, 0, 0]  # padding "same"
        td["action"] = torch.tensor([2, 3])
        out = env.step(td)["next"]
        assert _states(out["observation_window"][0]) == [0, 0, 2] and _states(out["observation_window"][1]) == [0, 0, 3]
        assert env.state_spec["observation_window"].shape == (2, 3, 4)

    def test_transform_model(self):
        # The transform computes the next window offline; a Q-network reads it.
        next_window = ("next", "observation_window")
        actor = make_q_actor("lstm", feature_dim=4, num_actions=4, observation_key=next_window, action_mask_key=None)
        model = nn.Sequential(ObservationWindow(3), actor)
        td = TensorDict({"observation_window": torch.rand(5, 3, 4), ("next", "observation"): torch.rand(5, 4)}, [5])
        out = model(td)
        assert out["action"].shape == (5,)
        assert torch.equal(out[next_window][:, -1], td["next", "observation"])
        assert torch.equal(out[next_window][:, :2], td["observation_window"][:, 1:])

    @pytest.mark.parametrize("rbclass", [ReplayBuffer, TensorDictReplayBuffer])
    def test_transform_rb(self, rbclass, stack_env):
        # Store transitions without the next window (half the memory); the transform rebuilds it on sample.
        env = stack_env(4)
        data = env.rollout(12, lambda td: td.set("action", torch.randint(6, (4,))), break_when_any_done=False)
        data = data.reshape(-1)
        rb = rbclass(storage=LazyTensorStorage(len(data)))
        rb.extend(data.exclude(("next", "observation_window")))
        rb.append_transform(ObservationWindow(3))
        sample, info = rb.sample(16, return_info=True)
        assert torch.equal(sample["next", "observation_window"], data["next", "observation_window"][info["index"]])

    def test_transform_inverse(self):
        pytest.skip("ObservationWindow has no inverse: it only writes outputs.")


class TestSemantics:
    def test_fifo_after_scripted_moves_and_epsilon_steps(self, eps_task, world_env):
        env = TransformedEnv(world_env(1, max_steps=None), Compose(LDGBAProduct(eps_task()), ObservationWindow(3)))
        td = env.reset()
        windows = []
        for action in [1, 2, 5, 3, 0, 4, 2]:  # 5 and 4: ε actions (the second one masked: a held self-loop)
            td["action"] = torch.tensor([action])
            td = env.step(td)
            windows.append(_states(td["next", "observation_window"]))
            td = step_mdp(td)
        assert windows == [[0, 0, 1], [0, 1, 2], [0, 1, 2], [1, 2, 3], [2, 3, 0], [2, 3, 0], [3, 0, 2]]

    def test_constant_padding(self, window_env):
        env = window_env(1, padding="constant", padding_value=-1.0)
        td = env.reset()
        assert td["observation_window"][0, :2].eq(-1).all() and _states(td["observation_window"][0, 2]) == [0]
        assert env.observation_spec["observation_window"].space.low.min() == -1
        td["action"] = torch.tensor([3])
        assert env.step(td)["next", "observation_window"][0, 1:].tolist() == [[1, 0, 0, 0], [0, 0, 0, 1]]

    def test_size_one_is_the_observation(self, world_env):
        env = TransformedEnv(world_env(2), ObservationWindow(1))
        data = env.rollout(5, lambda td: td.set("action", torch.tensor([1, 2])))
        assert torch.equal(data["next", "observation_window"][..., 0, :], data["next", "observation"])

    def test_partial_reset_keeps_other_rows(self, window_env):
        env = window_env(2)
        td = env.reset().set("action", torch.tensor([1, 2]))
        td = step_mdp(env.step(td))
        td["_reset"] = torch.tensor([[True], [False]])
        reset = env.reset(td)
        assert _states(reset["observation_window"][0]) == [0, 0, 0]
        assert _states(reset["observation_window"][1]) == [0, 0, 2]


class TestBadInput:
    @pytest.mark.parametrize("size", [0, -1, 2.5, True, "3"])
    def test_bad_size(self, size):
        with pytest.raises(ConfigError, match=r"ObservationWindow: size must be an integer >= 1"):
            ObservationWindow(size)

    def test_bad_padding(self):
        with pytest.raises(ConfigError, match="padding='zeros' is not one of"):
            ObservationWindow(3, padding="zeros")
        with pytest.raises(ConfigError, match="padding_value=1.0 is used only with padding='constant'"):
            ObservationWindow(3, padding_value=1.0)
        with pytest.raises(ConfigError, match="padding_value must be a number"):
            ObservationWindow(3, padding="constant", padding_value="0")

    def test_missing_key(self, stack_env, world_env):
        with pytest.raises(ConfigError, match="has no 'pixels'"):
            TransformedEnv(world_env(), ObservationWindow(3, in_key="pixels")).reset()
        env = stack_env(2)
        td = env.reset().exclude("observation_window").set("action", torch.tensor([0, 1]))
        with pytest.raises(ConfigError, match="no 'observation_window' \\(the root state written by reset"):
            env.step(td)
        with pytest.raises(ConfigError, match="LDGBAProduct: .*no 'q'"):
            env.step(td.exclude("q"))
        with pytest.raises(ConfigError, match="has 'observation_window' but no 'next' entry"):
            ObservationWindow(3)(TensorDict({"observation_window": torch.zeros(2, 3, 4)}, [2]))
