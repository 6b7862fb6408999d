"""``check_env_specs`` on every env and product stack the library ships, batched and under Serial/ParallelEnv."""

from __future__ import annotations

from functools import partial

import pytest
from torchrl.envs import GymEnv, ParallelEnv, SerialEnv
from torchrl.envs.utils import check_env_specs

from torchrl_ltl.envs import (
    GYM_IDS,
    OFFICE_GYM_IDS,
    OFFICE_TASKS,
    PAPER_GRIDWORLDS,
    PLPOMDPEnv,
    WarehouseEnv,
    make_product_env,
    make_warehouse_env,
    office_model,
    office_setting,
    paper_gridworld,
)
from torchrl_ltl.envs.bullet import OfficeBulletEnv, as_torchrl_env, bullet_product_env


def _check(env) -> None:
    try:
        check_env_specs(env, seed=0)
    finally:
        env.close(raise_if_closed=False)


def _paper_stack(name: str, num_envs: int = 3, **kwargs):
    setting = PAPER_GRIDWORLDS[name]
    return make_product_env(
        paper_gridworld(name), setting.formula, num_envs=num_envs, max_steps=20, reward_mode=setting.reward_mode,
        seed=0, **kwargs,
    )  # fmt: skip


def _office_stack(setting: str, task: str, num_envs: int = 3, **kwargs):
    paper = office_setting(setting, task)
    model = office_model(setting, task=task)
    return make_product_env(model, paper.formula, num_envs=num_envs, max_steps=20, history_size=5, seed=0, **kwargs)


@pytest.mark.parametrize("name", sorted(PAPER_GRIDWORLDS))
def test_paper_worlds_and_their_products(name):
    _check(PLPOMDPEnv(paper_gridworld(name), num_envs=3, max_steps=20, seed=0))
    for history in ("q", "label", None):
        _check(_paper_stack(name, history=history))
    _check(_paper_stack(name, epsilon="random"))


@pytest.mark.parametrize("setting", ["four_direction", "one_direction"])
@pytest.mark.parametrize("task", sorted(OFFICE_TASKS))
def test_office_worlds_and_their_products(setting, task):
    _check(PLPOMDPEnv(office_model(setting, task=task), num_envs=3, seed=0))
    _check(_office_stack(setting, task))


def test_warehouse_and_its_stack():
    _check(WarehouseEnv(3, seed=0))
    _check(make_warehouse_env(3, seed=0))


@pytest.mark.parametrize("batched", [SerialEnv, partial(ParallelEnv, mp_start_method="fork")])
def test_stacks_under_batched_envs(batched):
    _check(batched(2, partial(_paper_stack, "task", 2)))
    _check(batched(2, partial(make_warehouse_env, 2, seed=0)))


@pytest.mark.parametrize("env_id", sorted(GYM_IDS) + sorted(OFFICE_GYM_IDS))
def test_gymnasium_ids_through_torchrl(env_id):
    _check(GymEnv(env_id, categorical_action_encoding=True))


@pytest.mark.parametrize("task", sorted(OFFICE_TASKS))
@pytest.mark.parametrize("observation", ["four_direction", "one_direction"])
def test_pybullet_office_and_its_product_stack(task, observation):
    # The one-direction experiments also window the moves (PreviousAction): the robot's stack must too.
    _check(as_torchrl_env(OfficeBulletEnv(success=1.0)))
    setting = office_setting(observation, task)
    tabular = _office_stack(observation, task, num_envs=1, previous_action=observation == "one_direction")
    bullet = OfficeBulletEnv(observation, start=setting.start, render_size=32)
    _check(bullet_product_env(tabular, bullet, seed=0))
