"""The tabular office: tables read from the layout, agreement with the PyBullet office, specs, gymnasium ids."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.envs.utils import check_env_specs

from torchrl_ltl.envs import (
    OFFICE_GYM_IDS,
    OFFICE_LAYOUT,
    OFFICE_TASKS,
    PaperSetting,
    PLPOMDPEnv,
    PLPOMDPGymEnv,
    office_model,
    office_setting,
)
from torchrl_ltl.errors import ConfigError, ProbabilityError

SETTINGS = ("four_direction", "one_direction")
# Room of each cell, typed again from the layout's comment and the paper's figure description.
ROOMS = {(0, 0): "a", (1, 0): "b", (2, 0): "c", (3, 0): "d", (1, 2): "S", (2, 2): "Print", (1, 3): "Sply"}
UP, DOWN, RIGHT, LEFT = range(4)


def state(row: int, col: int) -> int:
    return row * 4 + col


def test_tables_have_the_papers_sizes_and_labels():
    model = office_model()
    assert (model.num_states, model.num_actions) == (16, 4)
    assert model.action_names == ("up", "down", "right", "left")
    assert model.aps == ("a", "b", "c", "d", "S", "Print", "Sply") and model.rewards is None
    values, probs = model.label_distribution()
    assert probs.eq(1).all() and values.shape == (16, 1)
    for cell in range(16):
        room = ROOMS.get(divmod(cell, 4))
        assert model.label_names(int(values[cell, 0])) == (() if room is None else (room,))
    assert model.initial[state(1, 0)] == 1 and model.initial.sum() == 1  # Task 1 starts in office b


def test_four_direction_observations():
    model = office_model("four_direction")
    assert model.num_observations == 13 and model.num_features == 16
    assert model.observations.eq(model.observations.max(-1, keepdim=True).values).sum(-1).eq(1).all()
    index = model.observations.argmax(-1)
    # The authors' office map aliases (0,0)/(3,0) and (1,0)/(2,0)/(2,2); every other cell is seen uniquely.
    groups = {}
    for cell in range(16):
        groups.setdefault(int(index[cell]), []).append(divmod(cell, 4))
    shared = sorted(cells for cells in groups.values() if len(cells) > 1)
    assert shared == [[(0, 0), (3, 0)], [(1, 0), (2, 0), (2, 2)]]
    # b and c show wall, wall, wall, door (N, W, S, E); features are four one-hots over hallway, wall, door, window.
    assert model.observation_names[int(index[state(1, 0)])] == "wall/wall/wall/door"
    expected = torch.zeros(4, 4)
    expected[torch.arange(4), torch.tensor([1, 1, 1, 2])] = 1
    assert torch.equal(model.features[index[state(1, 0)]], expected.flatten())


def test_one_direction_observations():
    model = office_model("one_direction")
    assert model.observation_names == ("hallway", "wall", "door", "window", "table", "paint", "flower")
    assert torch.equal(model.features, torch.eye(7))
    assert torch.allclose(model.observations.sum(0).gt(0).double(), torch.ones(7, dtype=torch.float64))
    assert (model.observations * 4 - (model.observations * 4).round()).abs().max() < 1e-12  # quarters
    for room in ("b", "c"):  # the paper: wall 50 %, table 25 %, door 25 %
        row = model.observations[OFFICE_LAYOUT.resolve_cell(room)]
        assert row.tolist() == [0.0, 0.5, 0.25, 0.0, 0.25, 0.0, 0.0]


@pytest.mark.parametrize(
    ("cell", "action", "expected"),
    [
        ((1, 1), DOWN, {(2, 1): 0.9, (0, 1): 0.1 / 3, (1, 2): 0.1 / 3, (1, 0): 0.1 / 3}),  # 4-way hallway
        ((3, 2), RIGHT, {(3, 3): 0.9, (3, 1): 0.1}),  # corridor: the other open way takes the rest
        ((3, 2), UP, {(3, 2): 0.9, (3, 3): 0.05, (3, 1): 0.05}),  # into the wall: stays
        ((1, 0), RIGHT, {(1, 1): 0.9, (1, 0): 0.1}),  # b's single door: no other way to take, the rest stays
        ((1, 0), LEFT, {(1, 0): 0.9, (1, 1): 0.1}),
        ((0, 0), LEFT, {(0, 0): 0.9, (0, 1): 0.1}),  # a's window does not let the robot through
    ],
)
def test_motion_rows(cell, action, expected):
    row = torch.zeros(16, dtype=torch.float64)
    for target, p in expected.items():
        row[state(*target)] += p
    assert torch.allclose(office_model().transitions[state(*cell), action], row)


def test_walls_block_and_move_success_scales_the_noise():
    model = office_model(move_success=1.0)
    T = model.transitions
    assert T.eq(T.max(-1, keepdim=True).values).sum(-1).eq(1).all() and T.max(-1).values.eq(1).all()
    for cell in range(16):
        r, c = divmod(cell, 4)
        for action, (dr, dc) in enumerate([(-1, 0), (1, 0), (0, 1), (0, -1)]):
            target = int(T[cell, action].argmax())
            if OFFICE_LAYOUT.open_directions[cell, action]:
                assert target == state(r + dr, c + dc)
            else:
                assert target == cell
    # Every move joins cells whose shared side is a hallway or a door on both sides (the table is symmetric).
    reach = office_model().transitions.sum(1) > 0
    assert torch.equal(reach, reach.T)
    assert office_model(move_success=0.5).transitions[state(3, 2), RIGHT, state(3, 1)] == 0.5


def test_metadata_holds_the_papers_settings():
    for task, start in (("task1", (1, 0)), ("task2", (3, 1))):
        for setting in SETTINGS:
            model = office_model(setting, task=task)
            paper = model.metadata["paper"]
            assert isinstance(paper, PaperSetting) and paper == office_setting(setting, task)
            assert paper.formula == OFFICE_TASKS[task] and dict(paper.tasks) == dict(OFFICE_TASKS)
            assert (paper.gamma, paper.max_steps, paper.episodes, paper.reward) == (0.99, 300, 10_000, 10.0)
            assert paper.observation_setting == setting and model.metadata["layout"] is OFFICE_LAYOUT
            assert int(model.initial.argmax()) == state(*start)
    assert office_setting(task="task1").reward_mode == "frontier"
    assert office_setting(task="task2").reward_mode == "frontier"
    assert office_model(start="Print").initial[state(2, 2)] == 1
    assert office_model(start=(3, 3)).initial[15] == 1 and office_model(start=0).initial[0] == 1


def test_bad_arguments_name_the_value():
    with pytest.raises(ConfigError, match="observation setting 'two_direction'"):
        office_model("two_direction")
    with pytest.raises(ConfigError, match="office task 'task3'"):
        office_model(task="task3")
    with pytest.raises(ConfigError, match="room 'e' is not in this office"):
        office_model(start="e")
    with pytest.raises(ProbabilityError, match="success probability 1.5"):
        office_model(move_success=1.5)
    with pytest.raises(ConfigError, match="layout must be an OfficeLayout"):
        office_model(layout="office")


def test_tabular_office_does_not_import_pybullet():
    code = "import sys, torchrl_ltl.envs as e; e.office_model('one_direction'); print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("setting", SETTINGS)
def test_check_env_specs(setting):
    env = PLPOMDPEnv(office_model(setting), num_envs=3, max_steps=5)
    check_env_specs(env, seed=0)
    td = env.rollout(4, break_when_any_done=False)
    assert td["next", "observation"].shape == (3, 4, 16 if setting == "four_direction" else 7)
    assert td["state"][:, 0].eq(state(1, 0)).all() and td["label"][:, 0].eq(2).all()  # office b: bit 1


@pytest.mark.parametrize("env_id", sorted(OFFICE_GYM_IDS))
def test_gym_ids_pass_the_env_checker(env_id):
    env = gymnasium.make(env_id, render_mode="ansi")
    assert isinstance(env.unwrapped, PLPOMDPGymEnv) and env.spec.max_episode_steps == 300
    check_env(env.unwrapped)
    model = env.unwrapped.model
    assert model.metadata["paper"].observation_setting == OFFICE_GYM_IDS[env_id]
    observation, info = env.reset(seed=0)
    assert info["state"] == state(1, 0) and info["label_names"] == ("b",)
    assert np.array_equal(observation, model.features[info["observation_index"]].numpy())
    assert env.render() == "state 4 b (1, 0)"
    for t in range(300):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated and truncated == (t == 299)
    task2 = gymnasium.make(env_id, task="task2")
    assert task2.reset(seed=0)[1]["state"] == state(3, 1)
    env.close()
