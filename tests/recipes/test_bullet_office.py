"""recipes/bullet_office.py: the oracle and trained office policies driving the PyBullet TurtleBot."""

from __future__ import annotations

import importlib.util
import json
from dataclasses import replace

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from PIL import Image

from torchrl_ltl.envs.bullet import OfficeBulletEnv, bullet_product_env
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.training import BulletOfficeConfig, load_config, make_task_env, task_world

from .conftest import CONFIG_DIR, RECIPES

# Short runs: a moving action costs about 65 ms of wall time, a GIF frame a few ms at this size.
FAST = ["logger.backend=csv", "progress=false", "image_size=96", "animation.actions=4", "animation.record_every=240"]


@pytest.fixture(scope="module")
def bullet_recipe():
    """The script as a module (it imports no other script: what it shares with recipes/dqn.py is the library's)."""
    spec = importlib.util.spec_from_file_location("recipes_bullet_office", RECIPES / "bullet_office.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def bullet_cfg(tmp_path):
    def make(*overrides: str):
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            return compose(config_name="bullet_office", overrides=[*FAST, f"output_dir={tmp_path / 'out'}", *overrides])

    return make


@pytest.fixture(scope="module")
def trained_run(recipe, tmp_path_factory):
    """A tiny office Task 1 run with a checkpoint at its end and its model.pt."""
    from .conftest import SMOKE

    run_dir = tmp_path_factory.mktemp("office_run") / "run"
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(
            config_name="office_task1_4dir",
            overrides=[*SMOKE, f"run_dir={run_dir}", "checkpoint.interval_frames=128", "eval.final_episodes=0"],
        )
    recipe.train(cfg)
    return run_dir


def test_oracle_completes_a_task1_round_without_entering_s(bullet_recipe, bullet_cfg, tmp_path):
    metrics = bullet_recipe.run(bullet_cfg("policy=oracle", "experiment=office_task1_4dir", "steps=24", "seed=0"))
    assert metrics["rounds"] >= 1 and metrics["violations"] == 0 and metrics["episodes"] == 1
    assert metrics["moves"] == 24 and len(metrics["cells"]) == 24
    # The frontier pays the first Print and the first a | c of each round: at least 20 per completed round.
    assert metrics["reward"] >= 20 * metrics["rounds"] and metrics["accepting"] >= 2 * metrics["rounds"]
    out = tmp_path / "out"
    assert json.loads((out / "metrics.json").read_text()) == metrics
    assert (out / "path.png").stat().st_size > 10_000
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames > 4 and gif.size == (96, 96)
    assert (out / "logs" / "bullet_office-office_task1_4dir-oracle" / "scalars" / "bullet" / "rounds.csv").is_file()


def test_trained_checkpoint_and_model_drive_the_robot(recipe, bullet_recipe, bullet_cfg, trained_run):
    runs = {}
    for policy in ("model", "checkpoint"):
        cfg = bullet_cfg(f"policy={policy}", f"run_dir={trained_run}", "steps=5", "animation.actions=0")
        runs[policy] = bullet_recipe.run(cfg)
        assert runs[policy]["steps"] == 5 and runs[policy]["experiment"] == "office_task1_4dir"
        assert "animation" not in runs[policy]
    # The checkpoint written at the end of training holds the weights of model.pt: the same greedy drive.
    assert runs["model"]["cells"] == runs["checkpoint"]["cells"]

    # The oracle of a run solves the run's office task: the config comes from the run folder.
    oracle_cfg = bullet_recipe.training_config(load_config(bullet_cfg("policy=oracle", f"run_dir={trained_run}"),
                                                           BulletOfficeConfig))  # fmt: skip
    assert oracle_cfg.name == "office_task1_4dir" and oracle_cfg.env.history_size == 5
    cfg = load_config(bullet_cfg("policy=checkpoint", f"run_dir={trained_run}"), BulletOfficeConfig)
    run_cfg = bullet_recipe.training_config(cfg)
    model, setting, ldgba = task_world(run_cfg.env)
    tabular = make_task_env(run_cfg.env, model, ldgba, num_envs=1, max_steps=300, seed=0)
    from_checkpoint = bullet_recipe.make_policy(cfg, run_cfg, tabular, model, setting, ldgba)
    saved = torch.load(trained_run / "model.pt", weights_only=False)["actor"]
    assert all(torch.equal(v, saved[k]) for k, v in from_checkpoint.state_dict().items())
    best = bullet_recipe.make_policy(replace(cfg, policy="best"), run_cfg, tabular, model, setting, ldgba)
    assert best.state_dict().keys() == saved.keys()

    # The robot's env has the training env's keys and shapes (one env, unbatched): the actor reads it unchanged.
    env = bullet_product_env(tabular, OfficeBulletEnv("four_direction", start=setting.start, render_size=64), seed=0)
    try:
        td, reference = env.reset(), tabular.reset()
        assert td["observation_window"].shape == reference["observation_window"].shape[1:]
        assert td["q_history"].shape == reference["q_history"].shape[1:] and td["action_mask"].shape == (4,)
        q = from_checkpoint(td.clone())["action_value"]
        assert torch.allclose(q, from_checkpoint(td.clone().unsqueeze(0))["action_value"][0])
    finally:
        env.close()


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (["policy=model"], r"policy=model with run_dir=None"),
        (["policy=oracle"], r"policy=oracle with run_dir=None, experiment=None: give exactly one"),
        (["policy=model", "run_dir=/nonexistent/run"], r"run_dir='/nonexistent/run' is not a folder"),
        (["policy=oracle", "experiment=office_task3"], r"experiment='office_task3': no recipes/config"),
        (["policy=oracle", "experiment=task2_static_q"], r"env\.world is 'task': bullet_office runs office"),
        (
            ["policy=oracle", "experiment=office_task1_4dir", "success=0"],
            r"success=0\.0: expected a number in \(0, 1\]",
        ),
        (["policy=oracle", "experiment=office_task1_4dir", "steps=0"], r"steps=0: expected an integer in \[1, inf\)"),
    ],
)
def test_bad_config_raises(bullet_recipe, bullet_cfg, overrides, match):
    with pytest.raises(ConfigError, match=match):
        bullet_recipe.run(bullet_cfg(*overrides))


@pytest.mark.parametrize("override", ["policy=greedy", "logger.backend=mlflow"])
def test_schema_rejects_at_composition(bullet_cfg, override):
    with pytest.raises(ConfigCompositionException):
        bullet_cfg(override)


def test_run_without_model_or_checkpoint(bullet_recipe, bullet_cfg, tmp_path):
    empty = tmp_path / "empty_run"
    empty.mkdir()
    for policy, missing in (("model", "model.pt"), ("best", "best_policy"), ("checkpoint", "checkpoint")):
        with pytest.raises(ConfigError, match=rf"has no {missing} for policy={policy}"):
            bullet_recipe.run(bullet_cfg(f"policy={policy}", f"run_dir={empty}"))


def test_violations_end_episodes_and_are_counted(bullet_recipe, bullet_cfg, monkeypatch):
    # Without motion noise, "right" twice from office b goes through the hallway into S: a violation every two
    # moves, each ending its episode (the rejecting sink) and restarting the robot in b.
    monkeypatch.setattr(bullet_recipe, "make_policy", lambda *args: lambda td: td.set("action", torch.tensor(2)))
    cfg = bullet_cfg("policy=oracle", "experiment=office_task1_4dir", "steps=6", "success=1.0", "animation.actions=0")
    metrics = bullet_recipe.run(cfg)
    assert metrics["cells"] == [5, 6] * 3
    assert (metrics["violations"], metrics["episodes"], metrics["rounds"], metrics["reward"]) == (3, 3, 0, 0.0)


def test_a_recurrent_policy_drives_the_robot_with_its_memory(recipe, bullet_recipe, bullet_cfg, tmp_path):
    from .conftest import SMOKE

    run_dir = tmp_path / "recurrent_run"
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        overrides = [*SMOKE, f"run_dir={run_dir}", "network.kind=recurrent", "network.recurrent.memory_hidden=8"]
        cfg = compose(config_name="office_task1_1dir", overrides=overrides)
    recipe.train(cfg)
    metrics = bullet_recipe.run(bullet_cfg("policy=model", f"run_dir={run_dir}", "steps=4", "animation.actions=0"))
    assert metrics["moves"] == 4 and metrics["experiment"] == "office_task1_1dir"

    run_cfg = bullet_recipe.training_config(load_config(bullet_cfg("policy=model", f"run_dir={run_dir}"),
                                                        BulletOfficeConfig))  # fmt: skip
    model, setting, ldgba = task_world(run_cfg.env)
    tabular = make_task_env(run_cfg.env, model, ldgba, num_envs=1, max_steps=300, seed=0, memory=(1, 8))
    env = bullet_product_env(tabular, OfficeBulletEnv("one_direction", start=setting.start, render_size=64), seed=0)
    try:
        td = env.reset()
        assert td["recurrent_state_h"].shape == (1, 8) and bool(td["is_init"].all())
        model_cfg = load_config(bullet_cfg("policy=model", f"run_dir={run_dir}"), BulletOfficeConfig)
        actor = bullet_recipe.make_policy(model_cfg, run_cfg, tabular, model, setting, ldgba)
        _, td = env.step_and_maybe_reset(actor(td))
        assert not bool(td["is_init"].any()) and bool(td["recurrent_state_h"].abs().sum() > 0)  # carried on
    finally:
        env.close()
