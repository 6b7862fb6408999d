"""The gymnasium envs' render modes, as gymnasium checks them, and Stable-Baselines3 training on our ids."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from torchrl_ltl.envs import GYM_IDS, OFFICE_GYM_IDS, paper_gridworld
from torchrl_ltl.envs.bullet import OfficeBulletEnv

IDS = sorted(GYM_IDS) + sorted(OFFICE_GYM_IDS)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("render_mode", [None, "ansi", "rgb_array", "human"])
def test_render_modes_pass_gymnasiums_checker(env_id, render_mode, capsys):
    env = gymnasium.make(env_id, render_mode=render_mode)
    check_env(env.unwrapped, skip_render_check=False)  # also makes and renders the id in every declared mode
    capsys.readouterr()
    env.reset(seed=0)
    frame = env.render()
    if render_mode == "rgb_array":
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[-1] == 3
    elif render_mode == "ansi":
        assert isinstance(frame, str) and frame
    else:
        assert frame is None
    printed = capsys.readouterr().out
    assert bool(printed) == (render_mode == "human")
    env.close()


def test_rgb_array_marks_the_agent_where_it_stands():
    env = gymnasium.make("torchrl_ltl/GridTask-v0", render_mode="rgb_array")
    _, info = env.reset(seed=0)
    frame = env.render()
    grid = paper_gridworld("task").metadata["grid"]
    r, c = grid.cells[info["state"]]
    cell = frame[r * 16 : (r + 1) * 16, c * 16 : (c + 1) * 16]
    assert (cell[8, 8] == [20, 20, 20]).all() and not (cell[0, 0] == [20, 20, 20]).all()
    env.close()


def test_bullet_office_render_modes():
    assert OfficeBulletEnv.metadata["render_modes"] == ["rgb_array"]  # "human" would need a display
    env = OfficeBulletEnv(render_mode="rgb_array", render_size=32)
    env.reset(seed=0)
    assert env.render().shape == (32, 32, 3)
    env.close()


@pytest.mark.parametrize("algo", ["DQN", "PPO"])
def test_stable_baselines3_trains_on_our_ids(algo):
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env

    vec = make_vec_env("torchrl_ltl/GridTask-v0", n_envs=2, seed=0)  # asks for render_mode="rgb_array"
    kwargs = {"learning_starts": 32, "buffer_size": 256} if algo == "DQN" else {"n_steps": 32, "batch_size": 32}
    model = getattr(sb3, algo)("MlpPolicy", vec, seed=0, device="cpu", **kwargs)
    model.learn(total_timesteps=128)
    observation = vec.reset()
    action, _ = model.predict(observation, deterministic=True)
    observation, reward, done, info = vec.step(action)
    assert observation.shape == (2, 20) and action.shape == (2,) and "label" in info[0]
    frames = vec.get_images()
    assert len(frames) == 2 and frames[0].shape == (160, 160, 3)
    vec.close()
