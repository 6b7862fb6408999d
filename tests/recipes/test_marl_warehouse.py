"""recipes/marl_warehouse.py: a smoke run, resume, the offline W&B folder, the paper preset, bad configs."""

from __future__ import annotations

import importlib.util
import json
import sys

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.evaluation import JointOracle
from torchrl_ltl.training import RunCheckpoint

from .conftest import CONFIG_DIR, RECIPES
from .wandb_records import artifacts, config_keys, history, wait_for_exit

# 256 frames in 2 batches, 32-step episodes (8 finish), 2 updates per batch, a short evaluation per batch.
SMOKE = [
    "env.num_envs=8",
    "env.max_steps=32",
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
    "eval.final_episodes=4",
    "eval.oracle=false",
    "outputs.figures=false",
    "outputs.path_steps=32",
    "checkpoint.interval_frames=null",
    "logger.backend=none",
    "logger.interval_frames=128",
    "logger.progress=false",
]


@pytest.fixture(scope="module")
def marl():
    spec = importlib.util.spec_from_file_location("recipes_marl_warehouse", RECIPES / "marl_warehouse.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def make_cfg(tmp_path):
    def make(*overrides: str, smoke: bool = True):
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            return compose(
                config_name="marl_warehouse",
                overrides=[*(SMOKE if smoke else []), f"run_dir={tmp_path / 'run'}", *overrides],
            )

    return make


def _learners(tmp_path) -> tuple[int, list[dict]]:
    checkpoint = RunCheckpoint.newest_usable(tmp_path / "run")
    frames = RunCheckpoint.read(checkpoint, "progress")["frames"]
    return frames, RunCheckpoint.read(checkpoint, "learners")["learners"]


def _adam_steps(learners: list[dict]) -> list[set[int]]:
    return [{int(s["step"]) for s in learner["optimizer"]["state"].values()} for learner in learners]


def test_smoke_run(marl, make_cfg, tmp_path):
    metrics = marl.train(make_cfg("eval.oracle=true", "outputs.figures=true"))
    assert metrics["frames"] == 256 and metrics["updates"] == 2 * 2
    assert metrics["episodes"] == 8 and all(len(r) == 2 for r in metrics["episode_rewards"])
    assert [e["frames"] for e in metrics["evaluations"]] == [128, 256]
    final = metrics["final"]
    assert final["episodes"] == 4 and final["steps"] == 32 and final["collisions"] == 0
    exact = JointOracle(gamma=0.99).expected(32)  # the same world, task, reward and discount
    assert metrics["discounts"] == {"task": 0.99, "learner": 0.99}  # loss.gamma=null: the learner takes env.gamma
    assert final["oracle_delivered"] == pytest.approx(exact["delivered"])
    assert final["ratio_to_oracle"] == pytest.approx(final["return_mean"] / exact["return_mean"])
    # The team yardstick on the same 4 held-out episodes; the pooled belief delivers boxes within 32 steps.
    yardstick = metrics["yardstick"]
    assert yardstick["episodes"] == 4 and yardstick["steps"] == 32 and sum(yardstick["delivered"]) > 0
    assert final["delivered_ratio_to_yardstick"] == pytest.approx(sum(final["delivered"]) / sum(yardstick["delivered"]))
    assert final["ratio_to_yardstick"] == pytest.approx(final["return_mean"] / yardstick["return_mean"])
    on_disk = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert on_disk["final"]["delivered"] == list(final["delivered"]) and on_disk["config"]["name"] == "marl_warehouse"
    saved = torch.load(tmp_path / "run" / "model.pt", weights_only=False)["actors"]
    assert len(saved) == 2 and saved[0].keys() == saved[1].keys()
    assert any(not torch.equal(saved[0][k], saved[1][k]) for k in saved[0])  # two networks, not one shared
    for figure in ("reward_curve.png", "paths.png"):
        assert (tmp_path / "run" / figure).stat().st_size > 10_000


def test_no_yardstick_when_switched_off(marl, make_cfg):
    metrics = marl.train(make_cfg("eval.oracle=true", "eval.yardstick=false"))
    assert metrics["yardstick"] is None and "ratio_to_yardstick" not in metrics["final"]


def test_resume_continues_both_agents(marl, make_cfg, tmp_path):
    first = marl.train(make_cfg("checkpoint.interval_frames=128"))
    frames, learners = _learners(tmp_path)
    assert frames == 256 and _adam_steps(learners) == [{4}, {4}] and len(learners) == 2

    resumed = marl.train(make_cfg("checkpoint.interval_frames=128", "resume=true", "collector.total_frames=512",
                                  "eval.final_policy=last"))  # fmt: skip
    frames, learners = _learners(tmp_path)
    assert resumed["frames"] == frames == 512
    assert _adam_steps(learners) == [{8}, {8}]  # both optimisers went on from 4 steps
    assert [e["frames"] for e in resumed["evaluations"]] == [128, 256, 384, 512]
    assert resumed["episode_rewards"][: len(first["episode_rewards"])] == first["episode_rewards"]
    actors = torch.load(tmp_path / "run" / "model.pt", weights_only=False)["actors"]
    for actor, learner in zip(actors, learners, strict=True):  # the saved models are the last trained networks
        for key, value in actor.items():
            assert torch.equal(value, learner["loss"][f"value_network_params.{key}"]), key

    with pytest.raises(ConfigError, match="resume=false but .* holds a checkpoint; pass resume=true"):
        marl.train(make_cfg())


def test_n_step_returns_and_learning_rate_decay(marl, make_cfg, tmp_path):
    marl.train(make_cfg("loss.n_steps=3", "optim.lr_end=1e-4"))
    _, learners = _learners(tmp_path)
    # The first batch's last 3 steps wait for the next one, so only the second batch reaches learning_starts.
    assert _adam_steps(learners) == [{2}, {2}]
    assert [learner["optimizer"]["param_groups"][0]["lr"] for learner in learners] == [1e-4, 1e-4]  # at the end
    marl.train(make_cfg(f"run_dir={tmp_path / 'one_step'}"))
    one_step = RunCheckpoint.read(RunCheckpoint.newest_usable(tmp_path / "one_step"), "learners")["learners"]
    differs = [
        any(not torch.equal(value, other["loss"][key]) for key, value in learner["loss"].items())
        for learner, other in zip(learners, one_step, strict=True)
    ]
    assert differs == [True, True]  # same seed and batches: only the 3-step targets and the rate tell them apart


def test_resume_without_checkpoint(marl, make_cfg):
    with pytest.raises(ConfigError, match="resume=true but there is no checkpoint"):
        marl.train(make_cfg("resume=true"))


def test_offline_wandb_run_folder(marl, make_cfg, tmp_path, monkeypatch):
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    monkeypatch.setenv("NETRC", str(tmp_path / "no-netrc"))  # no credentials anywhere
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_DIR", str(tmp_path / "wandb-dir"))
    monkeypatch.setenv("WANDB_SILENT", "true")
    metrics = marl.train(make_cfg("logger.backend=wandb", "outputs.figures=true"))
    runs = list((tmp_path / "run" / "logs" / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(runs) == 1
    wait_for_exit(runs[0])
    logged = history(runs[0])
    for agent in (0, 1):
        delivered = [e["delivered"][agent] for e in metrics["evaluations"]]
        assert logged[f"eval/delivered_{agent}"] == pytest.approx(delivered)
        assert len(logged[f"train/loss_{agent}"]) == 2
    assert logged["eval/collisions"] == [0, 0] and logged["eval/step"] == [128, 256]
    assert logged["figures/paths/_type"] == ["image-file"] and logged["figures/reward_curve/_type"] == ["image-file"]
    assert {"env", "network", "loss", "optim"} <= config_keys(runs[0])
    assert artifacts(runs[0]) == [("marl_warehouse-seed0-model", "model")]


def test_paper_preset(marl, make_cfg):
    paper = make_cfg("marl_preset=paper", smoke=False)
    assert (paper.env.num_envs, paper.collector.frames_per_batch, paper.buffer.batch_size) == (1, 32, 32)
    assert paper.exploration.schedule == "exponential" and paper.exploration.eps_end == 0.001
    assert paper.collector.total_frames is None and paper.env.max_steps == 300  # 30,000 episodes x 300 steps
    assert paper.buffer.size == 1_000_000 and not paper.loss.double_dqn and paper.optim.max_grad_norm is None
    assert paper.network.message and paper.env.task is None  # the paper's network and automaton stay
    cfg = make_cfg("marl_preset=paper", "env.num_envs=1", "collector.frames_per_batch=32", "buffer.learning_starts=32",
                   "optim.updates_per_batch=1", "collector.total_frames=64", "buffer.size=64")  # fmt: skip
    metrics = marl.train(cfg)
    assert metrics["frames"] == 64 and metrics["updates"] == 2


def test_learner_discount_leaves_the_joint_oracle_at_the_task_discount(marl, make_cfg, tmp_path):
    # loss.gamma discounts the learners' targets only; env.gamma is the task's, which the joint oracle solves for.
    exact = {gamma: JointOracle(gamma=gamma).expected(32)["return_mean"] for gamma in (0.5, 0.99)}
    assert exact[0.5] < exact[0.99] - 0.01  # a myopic joint oracle delivers less in 32 steps
    base = ["eval.oracle=true", "eval.yardstick=false", "collector.total_frames=128", "eval.final_episodes=0"]
    learner_only = marl.train(make_cfg(*base, "loss.gamma=0.5"))
    assert learner_only["discounts"] == {"task": 0.99, "learner": 0.5}
    assert learner_only["oracle"]["return_mean"] == pytest.approx(exact[0.99])
    task = marl.train(make_cfg(*base, "env.gamma=0.5", f"run_dir={tmp_path / 'task'}"))
    assert task["discounts"] == {"task": 0.5, "learner": 0.5}
    assert task["oracle"]["return_mean"] == pytest.approx(exact[0.5])


def test_no_message_ablation(marl, make_cfg, tmp_path):
    marl.train(make_cfg("network.message=false", "collector.total_frames=128", "eval.final_episodes=0"))
    saved = torch.load(tmp_path / "run" / "model.pt", weights_only=False)["actors"]
    assert not any("partner" in key for key in saved[0])


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (["+env.windows=3"], r"Key 'windows' not in 'WarehouseEnvConfig' \(full key: env\.windows\)"),
        (["collector.frames_per_batch=100"], r"collector\.frames_per_batch=100 is not a multiple of env\.num_envs=8"),
        (["loss.gamma=1.0"], r"loss\.gamma=1\.0: expected a number in \(0, 1\)"),
        (["env.gamma=0"], r"env\.gamma=0\.0: expected a number in \(0, 1\)"),
        (["env.move_success=1.5"], r"env\.move_success=1\.5"),
        (["exploration.eps_init=0.01"], r"exploration\.eps_end=0\.05 exceeds exploration\.eps_init=0\.01"),
        (["network.mlp_cells=[32,0]"], r"network\.mlp_cells=\[32, 0\]: expected an integer in \[1, inf\) for each"),
        (["outputs.path_steps=33"], r"outputs\.path_steps=33 exceeds env\.max_steps=32"),
        (["buffer.batch_size=4096"], r"buffer\.batch_size=4096 exceeds buffer\.size=1024"),
        (["env.task=''"], r"env\.task='': expected null"),
        (
            ["env.task='GF(a & F b)'", "env.reward_mode=redesign"],
            r"reward_mode='redesign' never pays on this automaton",
        ),
    ],
)
def test_bad_config_raises_config_error(marl, make_cfg, overrides, match):
    with pytest.raises(ConfigError, match=match):
        marl.train(make_cfg(*overrides))


@pytest.mark.parametrize("override", ["network.history_encoding=bag", "logger.backend=tensorboard", "env.num_envs=x"])
def test_schema_rejects_at_composition(make_cfg, override):
    with pytest.raises(ConfigCompositionException):
        make_cfg(override)


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason='needs pip install -e ".[ray]"')
def test_ray_actors_collect_the_agents_batches(marl, make_cfg, tmp_path):
    # Two local Ray actors of 4 warehouses each: Ray stacks their [4, steps] batches, nested agents included.
    metrics = marl.train(make_cfg("collector.kind=ray", "collector.workers=2"))
    assert metrics["frames"] == 256 and metrics["updates"] == 2 * 2
    assert metrics["episodes"] == 8 and all(len(r) == 2 for r in metrics["episode_rewards"])
    assert (tmp_path / "run" / "model.pt").is_file() and metrics["final"]["episodes"] == 4
