"""OfficeBulletEnv: gymnasium API, moves of the abstraction executed by the robot, encodings, seeding."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from PIL import Image

from torchrl_ltl.envs.bullet import (
    DIRECTIONS,
    OFFICE_BULLET_ID,
    OFFICE_LAYOUT,
    STAY,
    OfficeBulletEnv,
    as_torchrl_env,
    save_animation,
)
from torchrl_ltl.errors import ConfigError, ProbabilityError

L = OFFICE_LAYOUT
SETTINGS = ["four_direction", "one_direction"]


@pytest.fixture(scope="module", params=SETTINGS)
def noiseless(request):
    env = OfficeBulletEnv(request.param, success=1.0)
    yield env
    env.close()


@pytest.mark.parametrize("setting", SETTINGS)
def test_passes_gymnasium_env_checker(setting):
    # made through gymnasium so the checker also builds the env in each declared render mode from its spec
    env = gym.make(OFFICE_BULLET_ID, observation_setting=setting, render_mode="rgb_array", render_size=64)
    assert isinstance(env.unwrapped, OfficeBulletEnv)
    check_env(env.unwrapped)
    env.close()


def test_every_action_from_every_cell_without_noise(noiseless):
    """Open directions end at the neighbouring cell centre facing the move; closed ones do not move at all."""
    headings = {"up": np.pi / 2, "down": -np.pi / 2, "right": 0.0, "left": np.pi}
    for cell in range(L.num_cells):
        for action, name in enumerate(DIRECTIONS):
            _, start = noiseless.reset(seed=0, options={"start": cell})
            _, reward, terminated, truncated, info = noiseless.step(action)
            target = int(L.neighbours[cell, action])
            assert int(info["state"]) == target and info["cell"].tolist() == list(L.cell_coords(target))
            distance = np.hypot(*(info["pose"][:2] - noiseless.scene.cell_centre(target)))
            if L.open_directions[cell, action]:
                assert int(info["move"]) == action and info["sim_steps"] > 0
                assert distance < 0.02, (L.cell_coords(cell), name, distance)
                yaw_error = (info["pose"][2] - headings[name] + np.pi) % (2 * np.pi) - np.pi
                assert abs(yaw_error) < 0.03
            else:
                assert int(info["move"]) == STAY and info["sim_steps"] == 0
                assert np.array_equal(info["pose"], start["pose"])
            assert (reward, terminated, truncated) == (0.0, False, False)


def test_observation_and_label_at_every_cell(noiseless):
    setting = noiseless.observation_setting
    features = L.observation_features(setting)
    support = L.observation_matrix(setting) > 0
    for cell in range(L.num_cells):
        obs, info = noiseless.reset(seed=cell, options={"start": cell})
        o = int(obs["observation_index"])
        assert int(info["label"]) == L.labels[cell] and int(info["state"]) == cell
        assert np.array_equal(obs["observation"], features[o]) and obs["observation"].dtype == np.float32
        assert support[cell, o]
        if setting == "four_direction":
            assert o == L.four_direction_index(cell)


def test_one_direction_observation_frequencies_match_the_model():
    env = OfficeBulletEnv("one_direction")
    cell = L.resolve_cell("d")
    counts = np.zeros(7)
    env.reset(seed=7)
    for _ in range(800):
        obs, _ = env.reset(options={"start": cell})
        counts[int(obs["observation_index"])] += 1
    env.close()
    # sd of a frequency near 0.25 over 800 draws is 0.015: 0.07 is over 4.5 sd
    np.testing.assert_allclose(counts / 800, L.observation_matrix("one_direction")[cell], atol=0.07)


def test_motion_noise_frequencies_match_the_model():
    """From the 4-way hallway cell (1, 1), "down" goes down 0.9 and each other way 0.1 / 3."""
    env = OfficeBulletEnv(success=0.9)
    cell, n = L.cell_index(1, 1), 90
    env.reset(seed=3)
    moves = []
    for _ in range(n):
        env.reset(options={"start": cell})
        _, _, _, _, info = env.step(DIRECTIONS.index("down"))
        moves.append(int(info["move"]))
        assert int(info["state"]) == L.neighbours[cell, moves[-1]]
    env.close()
    counts = np.bincount(moves, minlength=5)
    assert counts[STAY] == 0
    # binomial(90, 0.9): mean 81, sd 2.8; each other way: mean 3
    assert 68 <= counts[1] <= 89 and counts[[0, 2, 3]].sum() == n - counts[1]


def _run(env, seed, actions):
    obs, info = env.reset(seed=seed)
    trace = [(int(obs["observation_index"]), int(info["state"]), info["pose"].tobytes())]
    for a in actions:
        obs, _, _, _, info = env.step(a)
        trace.append((int(obs["observation_index"]), int(info["state"]), info["pose"].tobytes()))
    return trace


def test_seeded_runs_repeat_bit_for_bit():
    actions = [2, 1, 1, 3, 2, 0, 2, 2]
    a = OfficeBulletEnv("one_direction")
    b = OfficeBulletEnv("one_direction")
    first = _run(a, 11, actions)
    assert _run(b, 11, actions) == first  # a fresh simulator
    assert _run(a, 11, actions) == first  # the same simulator after a reset
    assert _run(a, 12, actions) != first  # another seed: other observations or moves
    a.close()
    b.close()


def test_truncation_and_reset_options():
    env = OfficeBulletEnv(max_steps=2, start=(3, 3))
    obs, info = env.reset(seed=0)
    assert info["cell"].tolist() == [3, 3]
    assert env.step(1)[3] is False and env.step(1)[3] is True
    _, info = env.reset(options={"start": "Print", "start_yaw": 1.0})
    assert int(info["state"]) == L.resolve_cell("Print") and abs(info["pose"][2] - 1.0) < 0.01
    env.close()


def test_bad_input_is_named():
    with pytest.raises(ConfigError, match="'three_direction'"):
        OfficeBulletEnv("three_direction")
    with pytest.raises(ProbabilityError, match="1.2"):
        OfficeBulletEnv(success=1.2)
    with pytest.raises(ConfigError, match="'human'"):
        OfficeBulletEnv(render_mode="human")
    with pytest.raises(ConfigError, match="kitchen"):
        OfficeBulletEnv(start="kitchen")
    env = OfficeBulletEnv()
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ConfigError, match="action 4"):
        env.step(4)
    with pytest.raises(ConfigError, match="'goal'"):
        env.reset(options={"goal": 3})
    env.close()


def test_render_draws_the_path_and_records_an_animation(tmp_path):
    env = OfficeBulletEnv(success=1.0, render_mode="rgb_array", render_size=128, record_every=120)
    env.reset(seed=0)
    blank = env.render()
    for action in (2, 1):  # b -> hallway (1, 1) -> hallway (2, 1)
        env.step(action)
    image = env.render()
    assert image.shape == (128, 128, 3) and image.dtype == np.uint8
    path_pixels = env.camera.to_pixels(np.asarray(env.path)).round().astype(int)
    col, row = path_pixels[len(path_pixels) // 2]
    assert image[row, col].tolist() == [20, 60, 220] != blank[row, col].tolist()
    assert len(env.frames) >= 4  # reset, every 120 sim steps, after each action
    path = save_animation(env.frames, os.path.join(tmp_path, "office.gif"))
    gif = Image.open(path)
    assert gif.size == (128, 128) and 1 < gif.n_frames <= len(env.frames)  # PIL merges identical frames
    assert OfficeBulletEnv(render_mode=None).render() is None
    env.close()


def test_torchrl_wrapper_gives_the_tabular_keys():
    import torch
    from torchrl.envs.utils import check_env_specs

    env = as_torchrl_env(OfficeBulletEnv(success=1.0))
    check_env_specs(env)
    td = env.reset(seed=0)
    assert td["label"].item() == 1 << env.aps.index("b") and td["state"].item() == L.resolve_cell("b")
    assert td["observation_index"].dtype == torch.int64 and td["observation"].shape == (16,)
    assert td["hold"].item() is False
    td["action"] = torch.tensor(DIRECTIONS.index("right"))
    out = env.step(td)["next"]
    assert out["state"].item() == L.cell_index(1, 1) and out["label"].item() == 0
    assert out["observation_index"].item() == L.four_direction_index(L.cell_index(1, 1))
    env.close()


def test_torchrl_hold_freezes_the_world():
    import torch
    from torchrl.envs import SerialEnv

    env = as_torchrl_env(OfficeBulletEnv(success=1.0, max_steps=1))
    td = env.reset(seed=0)
    gym_env = env.env._env
    pose = gym_env.robot.pose()
    td["action"] = torch.tensor(DIRECTIONS.index("right"))
    td["hold"] = torch.tensor(True)
    held = env.step(td)["next"]
    assert np.array_equal(gym_env.robot.pose(), pose)  # no simulation ran
    for key in ("observation", "observation_index", "label", "state", "done", "truncated"):
        assert torch.equal(held[key], td[key]), key
    assert held["reward"].item() == 0.0
    td = held.clone().set("action", torch.tensor(DIRECTIONS.index("right")))
    moved = env.step(td)["next"]  # the held step did not count towards max_steps=1: this one truncates
    assert moved["state"].item() == L.cell_index(1, 1) and moved["truncated"].item()
    env.close()

    batch = SerialEnv(2, lambda: as_torchrl_env(OfficeBulletEnv(success=1.0)))
    td = batch.reset()
    td["action"] = torch.tensor([2, 2])
    td["hold"] = torch.tensor([True, False])
    assert batch.step(td)["next", "state"].tolist() == [L.resolve_cell("b"), L.cell_index(1, 1)]
    batch.close()


def _shortest_path_policy(goal_cells: set[int], avoid: int) -> np.ndarray:
    """Action per cell along a shortest path (on the layout's open directions, never through ``avoid``)."""
    distance = {c: 0 for c in goal_cells}
    frontier = list(goal_cells)
    while frontier:  # breadth-first from the goals, over reversed moves (edges are symmetric)
        nxt = []
        for cell in frontier:
            for there in L.neighbours[cell]:
                there = int(there)
                if there not in distance and there != avoid:
                    distance[there] = distance[cell] + 1
                    nxt.append(there)
        frontier = nxt
    policy = np.zeros(L.num_cells, dtype=np.int64)
    for cell in range(L.num_cells):
        opened = np.flatnonzero(L.open_directions[cell])
        options = [(distance.get(int(L.neighbours[cell, a]), 99), int(a)) for a in opened]
        policy[cell] = min(options)[1] if options else 0
    return policy


def test_a_planner_completes_task1_rounds_under_motion_noise():
    """Print, then a or c, repeatedly, never entering S: the robot executes a shortest-path plan (fixed seed)."""
    aps = OFFICE_LAYOUT.aps
    bit = {name: 1 << aps.index(name) for name in aps}
    to_print = _shortest_path_policy({L.resolve_cell("Print")}, avoid=L.resolve_cell("S"))
    to_office = _shortest_path_policy({L.resolve_cell("a"), L.resolve_cell("c")}, avoid=L.resolve_cell("S"))
    env = OfficeBulletEnv(success=0.9)
    _, info = env.reset(seed=0)
    carrying, rounds, labels = False, 0, []
    for _ in range(40):
        cell = int(info["state"])
        _, _, _, _, info = env.step(int((to_office if carrying else to_print)[cell]))
        label = int(info["label"])
        labels.append(label)
        if label & bit["Print"]:
            carrying = True
        elif carrying and label & (bit["a"] | bit["c"]):
            carrying, rounds = False, rounds + 1
    env.close()
    assert not any(label & bit["S"] for label in labels)
    assert rounds >= 1
