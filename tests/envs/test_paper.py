"""The paper's grid worlds: cell sets (the paper and the authors' code), start distributions, noise rows, events,
settings."""

from __future__ import annotations

import pytest
import torch

from torchrl_ltl.envs import PAPER_GRIDWORLDS, paper_gridworld, paper_setting
from torchrl_ltl.errors import ConfigError


def block(rows, cols) -> set[tuple[int, int]]:
    return {(r, c) for r in rows for c in cols}


# (row, col), typed again from the paper's maps and the authors' code.
GOAL_B = block((0, 1), (4, 5)) | block((4, 5), (0, 1)) | block((4, 5), (4, 5)) | block((4, 5), (8, 9))
GOAL_B |= block((8, 9), (4, 5))
TASK_B = block((0, 1), (0, 1)) | block((8, 9), (8, 9))
A = block((8, 9), (0, 1))
B = block((0, 1), (8, 9))
C = block((4, 5), (4, 5))


def symbols(model, symbol) -> set[tuple[int, int]]:
    grid = model.metadata["grid"]
    return {(r, c) for r in range(10) for c in range(10) if grid.symbol((r, c)) == symbol}


@pytest.mark.parametrize(
    ("name", "obstacles", "cells"),
    [("goal", GOAL_B, {"a": A, "b": B}), ("task", TASK_B, {"a": A, "b": B, "c": C})],
)
def test_cell_sets(name, obstacles, cells):
    model = paper_gridworld(name)
    grid = model.metadata["grid"]
    assert grid.shape == (10, 10)
    assert symbols(model, "B") == obstacles
    for symbol, expected in cells.items():
        assert symbols(model, symbol) == expected
    assert model.num_states == 100 - len(obstacles) and model.num_features == 20
    assert model.aps == tuple(sorted(cells))
    trap_states = {grid.state(cell) for cell in cells.get("c", ())}
    for s in trap_states:
        assert model.transitions[s, :, s].eq(1).all()


def test_start_distributions():
    goal = paper_gridworld("goal")
    grid = goal.metadata["grid"]
    assert sorted(grid.cells[s] for s in goal.initial.nonzero().flatten().tolist()) == sorted(A)
    assert torch.allclose(goal.initial[goal.initial > 0], torch.tensor(0.25, dtype=torch.float64))
    task = paper_gridworld("task")
    grid = task.metadata["grid"]
    starts = {grid.cells[s] for s in task.initial.nonzero().flatten().tolist()}
    assert starts == {(r, c) for r in range(10) for c in range(10)} - TASK_B - C and len(starts) == 88
    verification = paper_gridworld("task", start=paper_setting("task").eval_start)
    assert verification.initial[verification.metadata["grid"].state((4, 7))] == 1.0


def test_noise_rows_of_the_task_map():
    model = paper_gridworld("task")
    grid = model.metadata["grid"]
    s = grid.state((4, 7))
    up = torch.zeros(92, dtype=torch.float64)
    up[[grid.state((3, 7)), grid.state((4, 6)), grid.state((4, 8))]] = torch.tensor([0.9, 0.05, 0.05]).double()
    assert torch.allclose(model.transitions[s, 0], up)
    # Next to the top-left obstacle block: moving left from (2, 1) goes to (2, 0); up is blocked (1, 1) and stays.
    s = grid.state((2, 1))
    assert model.transitions[s, 0, s].item() == pytest.approx(0.9)
    assert model.transitions[s, 1, grid.state((2, 0))].item() == pytest.approx(0.9)
    # Observation of (2, 1): 6 valid neighbours ((1, 0) and (1, 1) are B).
    omega = model.observations[s]
    assert omega[s].item() == pytest.approx(0.9)
    neighbours = [(1, 2), (2, 0), (2, 2), (3, 0), (3, 1), (3, 2)]
    assert torch.allclose(omega[[grid.state(n) for n in neighbours]], torch.full((6,), 0.1 / 6, dtype=torch.float64))
    assert omega.sum().item() == pytest.approx(1.0)
    # Observation of a corner: 3 neighbours.
    corner = grid.state((9, 0))
    assert sorted(model.observations[corner].unique().tolist()) == pytest.approx([0.0, 0.1 / 3, 0.9])


@pytest.mark.parametrize(
    ("name", "dynamic", "at_a", "at_b"),
    [
        ("task", None, {1: 1.0}, {2: 1.0}),
        ("task_dynamic", None, {1: 0.9, 2: 0.1}, {2: 0.9, 1: 0.1}),
        ("task_dynamic", "swap", {1: 0.9, 2: 0.1}, {2: 0.9, 1: 0.1}),
        ("task_dynamic", "suppress", {1: 0.9, 0: 0.1}, {2: 0.9, 0: 0.1}),
    ],
)
def test_events(name, dynamic, at_a, at_b):
    model = paper_gridworld(name, dynamic=dynamic)
    grid = model.metadata["grid"]
    table = model.label_table()  # bits: a = 1, b = 2, c = 4

    def dist(cell):
        return {label: p for label, p in enumerate(table[grid.state(cell)].tolist()) if p > 0}

    for cell in A:
        assert dist(cell) == pytest.approx(at_a)
    for cell in B:
        assert dist(cell) == pytest.approx(at_b)
    for cell in C:
        assert dist(cell) == {4: 1.0}
    assert dist((4, 7)) == {0: 1.0}


def test_settings_metadata():
    goal, task, dynamic = (paper_gridworld(n).metadata["paper"] for n in ("goal", "task", "task_dynamic"))
    assert (goal.formula, goal.gamma, goal.max_steps, goal.episodes) == ("GF b", 0.98, 500, 1000)
    assert (task.formula, task.gamma, task.max_steps, task.episodes) == ("GF(a & F b) & G !c", 0.99, 600, 15000)
    assert task.tasks["task1"] == "(GF a | GF b) & G !c" and task.eval_start == (4, 7)
    assert dynamic.dynamic == "swap" and paper_setting("task_dynamic", "suppress").dynamic == "suppress"
    assert task.dynamic is None and task.reward == 10.0
    assert set(PAPER_GRIDWORLDS) == {"goal", "task", "task_dynamic"}


def test_bad_names_and_options():
    with pytest.raises(ConfigError, match=r"unknown paper grid world 'office'; choose one of \['goal', 'task'"):
        paper_gridworld("office")
    with pytest.raises(ConfigError, match="applies only to 'task_dynamic'"):
        paper_gridworld("task", dynamic="swap")
    with pytest.raises(ConfigError, match="is not one of"):
        paper_gridworld("task_dynamic", dynamic="flip")


def test_goal_world_reward_option():
    model = paper_gridworld("goal", rewards={"b": 10.0})
    grid = model.metadata["grid"]
    goal_states = [grid.state(cell) for cell in B]
    assert model.rewards[:, :, goal_states].eq(10).all() and model.rewards.sum() == 10 * 80 * 4 * 4
