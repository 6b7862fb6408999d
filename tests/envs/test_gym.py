"""The gymnasium adapter: env_checker, registered ids, info, seeding, rewards, time limits, errors."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from torchrl_ltl.envs import GYM_IDS, OFFICE_GYM_IDS, PLPOMDP, PLPOMDPGymEnv, paper_gridworld, register_gym_envs
from torchrl_ltl.errors import ConfigError


@pytest.mark.parametrize("env_id", sorted(GYM_IDS))
def test_registered_ids_pass_the_env_checker(env_id):
    env = gymnasium.make(env_id, render_mode="ansi")
    check_env(env.unwrapped)
    observation, info = env.reset(seed=0)
    assert env.observation_space.contains(observation) and env.action_space.n == 4
    assert set(info) == {"label", "label_names", "observation_index", "state"}
    assert np.array_equal(observation, env.unwrapped.model.features[info["observation_index"]].numpy())
    assert "@" in env.render()
    env.close()


def test_registration_is_idempotent_and_time_limits_follow_the_paper():
    register_gym_envs()
    assert gymnasium.spec("torchrl_ltl/GridGoal-v0").max_episode_steps == 500
    assert gymnasium.spec("torchrl_ltl/GridTask-v0").max_episode_steps == 600
    env = gymnasium.make("torchrl_ltl/GridTaskDynamic-v0", dynamic="suppress")
    assert env.unwrapped.model.metadata["paper"].dynamic == "suppress"
    env.reset(seed=1)
    for t in range(600):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated and truncated == (t == 599)


def test_goal_reward_and_labels_follow_the_state():
    env = gymnasium.make("torchrl_ltl/GridGoal-v0")
    model = env.unwrapped.model
    grid = model.metadata["grid"]
    _, info = env.reset(seed=3)
    assert grid.symbol(grid.cells[info["state"]]) == "a" and info["label_names"] == ("a",)
    g = np.random.default_rng(0)
    total, in_goal = 0.0, 0
    for _ in range(500):
        _, reward, _, truncated, info = env.step(int(g.choice([0, 3])))  # up or right: towards b
        symbol = grid.symbol(grid.cells[info["state"]])
        at_goal = symbol == "b"
        assert reward == (10.0 if at_goal else 0.0)
        assert info["label"] == model.label_bitmask((symbol,) if symbol in "ab" else ())
        total, in_goal = total + reward, in_goal + at_goal
    assert truncated and in_goal > 0 and total == 10.0 * in_goal


def trajectory(env: gymnasium.Env, seed: int) -> list[int]:
    _, info = env.reset(seed=seed)
    states = [info["state"], info["observation_index"]]
    for action in [0, 1, 2, 3] * 10:
        _, _, _, _, info = env.step(action)
        states += [info["state"], info["observation_index"], info["label"]]
    return states


def test_seeding_reproduces_episodes():
    env = PLPOMDPGymEnv(paper_gridworld("task_dynamic"))
    assert trajectory(env, 5) == trajectory(env, 5)
    assert trajectory(env, 5) != trajectory(env, 6)


def test_max_steps_render_and_errors():
    model = PLPOMDP(torch.ones(2, 1, 2) / 2, torch.eye(2), {}, [1.0, 0.0], aps=("p",))
    env = PLPOMDPGymEnv(model, max_steps=2, render_mode="ansi")
    assert env.render() == "(not reset)"
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(0)
    env.reset(seed=0)
    assert env.render().startswith("state ")
    assert env.step(0)[3] is False and env.step(0)[3] is True
    with pytest.raises(ConfigError, match=r"action 1 is out of range: this world has 1 actions \['a0'\]"):
        env.step(1)
    with pytest.raises(ConfigError, match="reset options"):
        env.reset(options={"state": 1})
    with pytest.raises(ConfigError, match="render_mode 'video' is not one of"):
        PLPOMDPGymEnv(model, render_mode="video")
    with pytest.raises(ConfigError, match="max_steps must be a positive int"):
        PLPOMDPGymEnv(model, max_steps=0)
    with pytest.raises(ConfigError, match="model must be a PLPOMDP"):
        PLPOMDPGymEnv("task")
    assert PLPOMDPGymEnv(model).render() is None


def test_ids_resolve_in_a_fresh_interpreter_without_an_import():
    # gymnasium's "module:id" form imports the package itself: no `import torchrl_ltl` before `gymnasium.make`.
    ids = sorted(GYM_IDS) + sorted(OFFICE_GYM_IDS)
    script = (
        "import sys, gymnasium\n"
        "assert 'torchrl_ltl' not in sys.modules\n"
        f"for env_id in {ids!r}:\n"
        "    observation, info = gymnasium.make('torchrl_ltl:' + env_id).reset(seed=0)\n"
        "    print(env_id, observation.shape[0], info['label_names'] is not None)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert [line.split()[0] for line in out.splitlines()] == ids
