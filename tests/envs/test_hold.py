"""HoldWrapper: held rows are not stepped and carry their data over; the others step; clear errors otherwise."""

from __future__ import annotations

from functools import partial

import pytest
import torch
from torchrl.envs import GymEnv, ParallelEnv, SerialEnv
from torchrl.envs.utils import check_env_specs

from torchrl_ltl.envs import HoldWrapper, PLPOMDPEnv, has_hold_input, paper_gridworld, steps_rows_apart
from torchrl_ltl.errors import ConfigError


def cartpole() -> GymEnv:
    return GymEnv("CartPole-v1", categorical_action_encoding=True)


@pytest.mark.parametrize(
    "make",
    [cartpole, partial(SerialEnv, 3, cartpole), partial(ParallelEnv, 3, cartpole, mp_start_method="fork")],
    ids=["single", "serial", "parallel"],
)
def test_specs_and_held_rows(make):
    env = HoldWrapper(make())
    try:
        check_env_specs(env, seed=0)
        assert has_hold_input(env) and not has_hold_input(env.env)
        td = env.reset()
        shape = env.batch_size
        hold = torch.tensor([True, False, True])[: shape.numel()].reshape(shape) if shape else torch.tensor(True)
        td["action"] = env.full_action_spec["action"].rand()
        td["hold"] = hold
        out = env.step(td)["next"]
        held = hold.reshape(-1)
        obs, before = out["observation"].reshape(-1, 4), td["observation"].reshape(-1, 4)
        assert (obs[held] == before[held]).all() and (obs[~held] != before[~held]).any(-1).all()
        assert (out["reward"].reshape(-1)[held] == 0).all() and (out["reward"].reshape(-1)[~held] == 1).all()
        assert not out["hold"].any()  # an output too, always False: a hold never lingers
    finally:
        env.close(raise_if_closed=False)


def test_every_row_held_does_not_call_the_env():
    env = HoldWrapper(SerialEnv(2, cartpole))
    td = env.reset()
    td["action"] = torch.tensor([0, 1])
    td["hold"] = torch.tensor([True, True])
    out = env.step(td)["next"]
    assert torch.equal(out["observation"], td["observation"]) and (out["reward"] == 0).all()
    moved = env.step(td.set("hold", torch.tensor([False, False])))["next"]
    assert (moved["observation"] != td["observation"]).any(-1).all()
    env.close()


def test_partial_step_mask_and_hold_combine():
    env = HoldWrapper(SerialEnv(3, cartpole))
    td = env.reset()
    td["action"] = torch.tensor([0, 1, 0])
    td["hold"] = torch.tensor([True, False, False])
    td["_step"] = torch.tensor([True, True, False])  # TorchRL's own skip mask: row 2 is left out too
    out = env.step(td)["next"]
    same = (out["observation"] == td["observation"]).all(-1)
    assert same.tolist() == [True, False, True]
    env.close()


def test_what_cannot_be_wrapped():
    assert steps_rows_apart(cartpole()) and steps_rows_apart(SerialEnv(2, cartpole))
    assert steps_rows_apart(PLPOMDPEnv(paper_gridworld("goal"), num_envs=4))
    vectorised = GymEnv("CartPole-v1", num_envs=3)  # a gymnasium vector env steps all rows at once
    assert not steps_rows_apart(vectorised)
    with pytest.raises(ConfigError, match=r"batch size \[3\] and steps all its rows at once.*SerialEnv"):
        HoldWrapper(vectorised)
    with pytest.raises(ConfigError, match="already takes a 'hold' input"):
        HoldWrapper(PLPOMDPEnv(paper_gridworld("goal")))
    with pytest.raises(ConfigError, match="must be a TorchRL EnvBase, got str"):
        HoldWrapper("CartPole-v1")
