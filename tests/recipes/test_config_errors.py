"""Bad configuration: the typed schema rejects unknown keys, wrong types and choices when Hydra composes; every
range and cross-key check raises ConfigError naming the offending key, before anything is built."""

from __future__ import annotations

import re

import pytest
from hydra.errors import ConfigCompositionException

from torchrl_ltl.errors import ConfigError


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (["optim.learning_rate=0.1"], r"Key 'learning_rate' not in 'OptimConfig'"),  # a typo is never ignored
        (["exploration.schedule=cosine"], r"Invalid value 'cosine', expected one of \[linear, exponential\]"),
        (["logger.backend=tensorboard"], r"Invalid value 'tensorboard', expected one of \[wandb, csv, none\]"),
        (["env.reward_mode=dense"], r"Invalid value 'dense', expected one of \[accepting, redesign, frontier\]"),
        (["loss.target_update=polyak"], r"Invalid value 'polyak'"),
        (["collector.frames_per_batch=abc"], r"Value 'abc' of type 'str' could not be converted to Integer"),
        (["seed=1.5"], r"Value '1.5' of type 'float' could not be converted to Integer"),
    ],
)
def test_schema_rejects_at_composition(make_cfg, overrides, match):
    with pytest.raises(ConfigCompositionException) as error:
        make_cfg("task2_static_q", *overrides)
    assert re.search(match, _messages(error.value)), _messages(error.value)


def _messages(error: BaseException | None) -> str:
    """The message of an exception and of its causes (Hydra wraps OmegaConf's validation error)."""
    parts = []
    while error is not None:
        parts.append(str(error))
        error = error.__cause__
    return "\n".join(parts)


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (["collector.frames_per_batch=100"], r"collector\.frames_per_batch=100 is not a multiple of env\.num_envs=8"),
        (["collector.frames_per_batch=0"], r"collector\.frames_per_batch=0: expected an integer in \[1, inf\)"),
        (["env.history=null"], r"env\.history=None with network\.kind=dual_lstm"),
        (["loss.gamma=1.0"], r"loss\.gamma=1\.0: expected a number in \(0, 1\)"),
        (["env.epsilon_prob=0.1"], r"env\.epsilon_prob=0\.1 applies only to env\.epsilon=random"),
        (["env.world=task_dynamic"], r"env\.dynamic=None with env\.world=task_dynamic"),
        (["env.automaton=authors", "env.task=GF a"], r"env\.automaton=authors with env\.task='GF a'"),
        (["exploration.eps_init=0.01"], r"exploration\.eps_end=0\.05 exceeds exploration\.eps_init=0\.01"),
        (["exploration.annealing_fraction=0"], r"exploration\.annealing_fraction=0\.0: expected a number in \(0, 1\]"),
        (["buffer.batch_size=4096"], r"buffer\.batch_size=4096 exceeds buffer\.size=1024"),
        (["optim.lr=-1"], r"optim\.lr=-1\.0: expected a number in \(0, inf\)"),
        (["seed=-1"], r"seed=-1: expected an integer in \[0, 4,294,967,295\]"),
        (["seed=4294967296"], r"seed=4294967296: expected an integer in \[0, 4,294,967,295\]"),
        (["network.dual_lstm.mlp_cells=[32,0]"], r"network\.dual_lstm\.mlp_cells=\[32, 0\]: .* for each entry"),
        (["device=gpu"], r"device='gpu' is not a torch device"),
        (["+env.windows=3"], r"Key 'windows' not in 'EnvConfig' \(full key: env\.windows\)"),  # added, not ignored
    ],
)
def test_bad_value_names_its_key(recipe, make_cfg, overrides, match):
    cfg = make_cfg("task2_static_q", "env.max_steps=600", *overrides)
    with pytest.raises(ConfigError, match=match):
        recipe.train(cfg)


def test_baseline_with_history(recipe, make_cfg):
    with pytest.raises(ConfigError, match=r"env\.history=q with network\.kind=lstm"):
        recipe.train(make_cfg("goal_lstm", "env.history=q"))


def test_unwritable_run_dir(recipe, make_cfg, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(ConfigError, match=r"run_dir='.*file/run' cannot be written"):
        recipe.train(make_cfg("task2_static_q", f"run_dir={blocker / 'run'}"))
