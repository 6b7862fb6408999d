"""The typed configs: schema errors become ConfigError naming the key, defaults are the library's, every
experiment file composes and loads."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore

from torchrl_ltl.defaults import (
    DEFAULT_GAMMA,
    DEFAULT_HISTORY_SIZE,
    DEFAULT_OBS_WINDOW,
    DEFAULT_REWARD,
    DEFAULT_REWARD_MODE,
)
from torchrl_ltl.envs import WAREHOUSE_MAX_STEPS
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import DualLSTMQNet
from torchrl_ltl.training import BulletOfficeConfig, DQNConfig, WarehouseConfig, config_dict, load_config

CONFIG_DIR = Path(__file__).resolve().parents[2] / "recipes" / "config"
SCHEMA_OF = {"marl_warehouse": WarehouseConfig, "bullet_office": BulletOfficeConfig}


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"optim": {"lrr": 0.1}}, r"Key 'lrr' not in 'OptimConfig' \(full key: optim\.lrr\)"),
        ({"exploration": {"schedule": "cosine"}}, r"Invalid value 'cosine', expected one of \[linear, exponential\]"),
        ({"collector": {"frames_per_batch": "many"}}, r"could not be converted to Integer \(full key: collector"),
        ({"loss": {"tau": 0.0}}, r"loss\.tau=0\.0: expected a number in \(0, 1\]"),
        ({"eval": {"stop_ratio": float("nan")}}, r"eval\.stop_ratio=nan: expected a number in \(0, inf\)"),
    ],
)
def test_schema_errors_are_config_errors(overrides, match):
    with pytest.raises(ConfigError, match=match):
        load_config(overrides, DQNConfig)


def test_defaults_are_the_librarys():
    dqn, warehouse = DQNConfig(), WarehouseConfig()
    env = dqn.env
    assert (env.reward, env.reward_mode, env.history_size, env.obs_window) == (
        DEFAULT_REWARD, DEFAULT_REWARD_MODE, DEFAULT_HISTORY_SIZE, DEFAULT_OBS_WINDOW)  # fmt: skip
    assert warehouse.env.reward_mode == DEFAULT_REWARD_MODE and warehouse.env.gamma == DEFAULT_GAMMA
    assert warehouse.env.max_steps == WAREHOUSE_MAX_STEPS
    assert dqn.loss.gamma is None and warehouse.loss.gamma is None  # null: the learner takes the task's discount
    sizes = dqn.network.sizes()
    assert sizes == {
        "observation_hidden": 20,
        "history_hidden": 8,
        "history_encoding": "one_hot",
        "mlp_cells": [32, 16],
    }
    net = DualLSTMQNet(20, 4, 3, **sizes)  # the network's own defaults, read from its signature
    assert net.observation_lstm.hidden_size == 20 and net.history_lstm.hidden_size == 8


def test_config_dict_is_plain_json():
    config = load_config({"env": {"history": "label"}}, DQNConfig)
    record = config_dict(config)
    assert json.loads(json.dumps(record)) == record and record["env"]["history"] == "label"
    assert load_config(record, DQNConfig) == config


def test_schemas_are_registered():
    names = set(ConfigStore.instance().list(""))
    assert {"dqn_schema.yaml", "marl_warehouse_schema.yaml", "bullet_office_schema.yaml"} <= names


@pytest.mark.parametrize("experiment", sorted(p.stem for p in CONFIG_DIR.glob("*.yaml")))
def test_every_experiment_file_composes_and_loads(experiment):
    # bullet_office's policy source is given on the command line.
    overrides = ["policy=oracle", "experiment=office_task1_4dir"] if experiment == "bullet_office" else []
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name=experiment, overrides=overrides)
    schema = SCHEMA_OF.get(experiment, DQNConfig)
    assert isinstance(load_config(cfg, schema), schema)
