"""Loads recipes/dqn.py as a module and composes its Hydra configs with small, fast settings.

Importing ``torchrl_ltl.training`` registers the recipes' schemas, which the experiment files start from."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

import torchrl_ltl.training  # noqa: F401  (registers the schemas in Hydra's ConfigStore)

RECIPES = Path(__file__).resolve().parents[2] / "recipes"
CONFIG_DIR = RECIPES / "config"
# The grid-world DQN experiments: every config but the bases (dqn.yaml, grid.yaml, office.yaml), the office
# experiments (their own smoke tests in test_office_configs.py) and the configs of the other recipes
# (bullet_office.py's, marl_warehouse.py's).
OFFICE_EXPERIMENTS = sorted(p.stem for p in CONFIG_DIR.glob("office_*.yaml"))
NOT_EXPERIMENTS = ("dqn", "grid", "office", "bullet_office", "marl_warehouse")
EXPERIMENTS = sorted(p.stem for p in CONFIG_DIR.glob("*.yaml") if p.stem not in (*NOT_EXPERIMENTS, *OFFICE_EXPERIMENTS))

# A few hundred frames, a handful of updates, a short evaluation: every stage of the recipe runs once.
SMOKE = [
    "env.num_envs=8",
    "collector.total_frames=256",
    "collector.frames_per_batch=128",
    "buffer.size=1024",
    "buffer.batch_size=32",
    "buffer.learning_starts=128",
    "optim.updates_per_batch=2",
    "exploration.annealing_frames=256",
    "eval.interval_frames=128",
    "eval.episodes=4",
    "eval.num_envs=4",
    "eval.steps=25",
    "eval.final_episodes=4",
    "outputs.figures=false",
    "outputs.path_steps=25",
    "checkpoint.interval_frames=null",
    "logger.backend=none",
    "logger.interval_frames=128",
    "logger.progress=false",
]


def _load_recipe():
    spec = importlib.util.spec_from_file_location("recipes_dqn", RECIPES / "dqn.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def recipe():
    """The recipe module (``recipes/dqn.py``)."""
    return _load_recipe()


@pytest.fixture
def make_cfg(tmp_path):
    """``make_cfg(experiment, *overrides)``: the composed config with the smoke settings, run_dir in tmp."""

    def make(experiment: str, *overrides: str, smoke: bool = True):
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            return compose(
                config_name=experiment,
                overrides=[*(SMOKE if smoke else []), f"run_dir={tmp_path / 'run'}", *overrides],
            )

    return make
