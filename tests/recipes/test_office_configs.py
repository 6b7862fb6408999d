"""The four office experiments of recipes/dqn.py: the paper's office settings, end to end on a few hundred frames."""

from __future__ import annotations

import json

import pytest
import torch
from hydra.errors import ConfigCompositionException

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.training import DQNConfig, load_config, make_task_env, task_world

from .conftest import OFFICE_EXPERIMENTS

# Oracle return per 300-step episode (benchmarks/oracle_values.py; the README's oracle table).
ORACLE = {"task1": 379.4, "task2": 2689.3}
FEATURES = {"four_direction": 16, "one_direction": 7}
# The one-direction experiments window each observation with the move that led to it (4 moves, one-hot).
WINDOW_FEATURES = {"four_direction": 16, "one_direction": 7 + 4}


def test_the_four_office_experiments_exist():
    assert OFFICE_EXPERIMENTS == ["office_task1_1dir", "office_task1_4dir", "office_task2_1dir", "office_task2_4dir"]


@pytest.mark.parametrize("experiment", OFFICE_EXPERIMENTS)
def test_office_experiment_runs(recipe, make_cfg, experiment, tmp_path):
    # Full-length evaluation episodes (the paper's 300 steps), so the oracle is the README's number.
    cfg = make_cfg(experiment, "eval.steps=null", "outputs.figures=true")
    setting = {"1dir": "one_direction", "4dir": "four_direction"}[experiment.rsplit("_", 1)[1]]
    task = experiment.split("_")[1]
    assert (cfg.env.world, cfg.env.observation_setting, cfg.env.task) == ("office", setting, task)

    metrics = recipe.train(cfg)
    # n-step returns hold back the last n - 1 steps of each env's row: 128 stored frames only after the second batch.
    assert metrics["frames"] == 256 and metrics["updates"] == (2 * 2 if cfg.loss.n_steps == 1 else 2)
    assert metrics["oracle_return"] == pytest.approx(ORACLE[task], abs=0.05)
    final = metrics["final"]
    assert final["episodes"] == 4 and final["steps"] == 300 and 0.0 <= final["ratio_to_oracle"]
    # The belief yardstick on the final evaluation's episodes, and every evaluation's ratio to it.
    yardstick = metrics["yardstick"]
    assert yardstick["policy"] == "qmdp_belief" and yardstick["episodes"] == 4 and yardstick["steps"] == 300
    assert final["ratio_to_yardstick"] == pytest.approx(final["return_mean"] / yardstick["return_mean"])
    assert all("ratio_to_yardstick" in e for e in metrics["evaluations"])
    run = tmp_path / "run"
    assert json.loads((run / "metrics.json").read_text())["config"]["env"]["observation_setting"] == setting
    # The office has no grid figure: its path is drawn in PyBullet by recipes/bullet_office.py.
    assert (run / "reward_curve.png").stat().st_size > 10_000 and not (run / "path.png").exists()

    # The actor was built on the office's observation features and the paper's settings.
    config = load_config(cfg, DQNConfig)
    model, paper, ldgba = task_world(config.env)
    assert (paper.max_steps, paper.gamma, model.num_features) == (300, 0.99, FEATURES[setting])
    saved = torch.load(run / "model.pt", weights_only=False)["actor"]
    observation_lstm = [v for k, v in saved.items() if k.endswith("weight_ih_l0")]
    assert WINDOW_FEATURES[setting] in {w.shape[1] for w in observation_lstm}
    env = make_task_env(config.env, model, ldgba, num_envs=2, max_steps=300, seed=0)
    td = env.reset()
    assert td["observation_window"].shape == (2, 5, WINDOW_FEATURES[setting])
    assert td["q_history"].shape == (2, cfg.env.history_size)
    start = model.state_names[int(td["state"][0])]
    assert start == {"task1": "b (1, 0)", "task2": "(3, 1)"}[task]


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (["env.observation_setting=null"], r"env\.observation_setting=None with env\.world=office"),
        (["env.task=GF a"], r"env\.task='GF a' with env\.world=office: expected one of \['task1', 'task2'\]"),
        (["env.automaton=authors"], r"env\.automaton=authors with env\.world=office"),
        (["env.world=task"], r"env\.observation_setting=four_direction with env\.world=task"),
    ],
)
def test_bad_office_config_names_its_key(recipe, make_cfg, overrides, match):
    with pytest.raises(ConfigError, match=match):
        recipe.train(make_cfg("office_task1_4dir", *overrides))


@pytest.mark.parametrize("override", ["env.observation_setting=two_direction", "env.world=offices"])
def test_office_choices_are_the_schemas(make_cfg, override):
    with pytest.raises(ConfigCompositionException):
        make_cfg("office_task1_4dir", override)
