"""torchrl_ltl.evaluation.plots: the paper-style curve numbers and the figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import make_product_env, paper_gridworld
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.evaluation import Oracle
from torchrl_ltl.evaluation.plots import (
    GridPath,
    paper_curve,
    paper_score,
    plot_grid_path,
    plot_reward_curves,
    record_path,
)


def test_paper_curve_and_score():
    returns = np.arange(1005.0)  # the incomplete last block is dropped
    episodes, points, smooth = paper_curve(returns, block=10, sma=50)
    assert len(points) == 100 and episodes[-1] == 1000 and points[0] == 4.5
    assert np.isnan(smooth[:49]).all() and smooth[49] == pytest.approx(points[:50].mean())
    assert paper_score(returns, block=10, last=100) == pytest.approx(points.mean())
    assert math.isnan(paper_score([1.0] * 5))  # not one complete block
    with pytest.raises(ConfigError, match="block must be an integer >= 1"):
        paper_curve(returns, block=0)


def test_reward_curves_figure():
    fig = plot_reward_curves([1.0] * 100, oracle=2.0, paper=1.5, sma=5)
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert "training" in labels and any(label.startswith("oracle") for label in labels)
    assert any(label.startswith("paper 2") or label.startswith("paper 1") for label in labels)


def test_path_with_frontier_colours_by_visited_sets():
    model = paper_gridworld("task")
    task2 = LDGBA.from_ltl(model.metadata["paper"].formula, aps=model.aps)  # one state, two sets
    env = make_product_env(model, task2, num_envs=1, seed=0)
    path = record_path(env, Oracle(model, task2, gamma=0.99).policy(), steps=120, seed=3)
    assert path.visited is not None and len(set(path.visited)) > 1 and path.reward >= 10
    assert len(path.states) == len(path.q) == len(path.visited) == len(path.epsilon) + 1
    fig = plot_grid_path(model.metadata["grid"], path)
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    states, markers = legend[:-2], legend[-2:]
    assert states[0] == "q0, no set visited" and {"q0, set 0 visited", "q0, set 1 visited"} & set(states)
    assert markers == ["start", "end"] and "acceptance sets visited" in fig.axes[0].get_legend().get_title().get_text()
    assert fig.axes[0].get_title().startswith("greedy episode")


def test_path_skips_epsilon_steps():
    grid = paper_gridworld("task").metadata["grid"]
    path = GridPath(states=[0, 0, 1], q=[0, 1, 1], visited=None, epsilon=[True, False], reward=0.0)
    fig = plot_grid_path(grid, path)
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["q1", "start", "end"]  # no jump drawn
