"""device=cuda end to end: envs, transforms, networks, replay buffer, learner and collectors on the GPU.

Skipped without a CUDA device, except the check that such a run is refused with a clear error."""

from __future__ import annotations

import importlib.util
import sys
from functools import partial

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict.nn import TensorDictSequential

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import make_egreedy_module, make_q_actor
from torchrl_ltl.training import (
    CollectorConfig,
    EnvConfig,
    EnvFactory,
    RunCheckpoint,
    make_collector,
    make_task_env,
    make_warehouse_stack,
    task_world,
    warehouse_world,
)
from torchrl_ltl.training.configs import WarehouseEnvConfig

from ..recipes.conftest import CONFIG_DIR, RECIPES, SMOKE

CUDA = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")


def _recipe(name: str):
    spec = importlib.util.spec_from_file_location(f"recipes_{name}_gpu", RECIPES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _cfg(tmp_path, experiment: str, *overrides: str):
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose(config_name=experiment, overrides=[*SMOKE, f"run_dir={tmp_path / 'run'}", *overrides])


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
def test_cuda_without_a_gpu_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="device='cuda' but this machine has no CUDA device; use device=cpu"):
        _recipe("dqn").train(_cfg(tmp_path, "goal_mlp", "device=cuda"))


@CUDA
def test_product_env_steps_on_cuda():
    cfg = EnvConfig(world="task", task="task2")
    model, _, ldgba = task_world(cfg)
    env = make_task_env(cfg, model, ldgba, num_envs=16, max_steps=20, seed=0, device="cuda")
    data = env.rollout(30, break_when_any_done=False)  # past the episode end: the auto-resets run on the GPU too
    devices = {value.device.type for value in data.values(True, True)}
    assert devices == {"cuda"} and data.batch_size == torch.Size([16, 30])


@CUDA
def test_warehouse_stack_steps_on_cuda():
    cfg = WarehouseEnvConfig(max_steps=20)
    world, ldgba = warehouse_world(cfg)
    env = make_warehouse_stack(cfg, world, ldgba, num_envs=8, seed=0, device="cuda")
    data = env.rollout(25, break_when_any_done=False)
    assert {value.device.type for value in data.values(True, True)} == {"cuda"}


@CUDA
def test_dqn_recipe_trains_on_cuda(tmp_path):
    metrics = _recipe("dqn").train(_cfg(tmp_path, "task2_static_q", "device=cuda", "outputs.figures=true"))
    assert metrics["frames"] == 256 and metrics["updates"] > 0 and metrics["final"]["episodes"] == 4
    saved = torch.load(tmp_path / "run" / "model.pt", weights_only=False)["actor"]
    assert {value.device.type for value in saved.values()} == {"cuda"}  # the network trained where it was asked to
    resumed = _recipe("dqn").train(_cfg(tmp_path, "task2_static_q", "device=cuda", "resume=true",
                                        "collector.total_frames=384"))  # fmt: skip
    assert resumed["frames"] == 384 and resumed["resumes"][0]["exact"]
    assert RunCheckpoint.read(RunCheckpoint.newest_usable(tmp_path / "run"), "progress")["frames"] == 384


@CUDA
def test_warehouse_recipe_trains_on_cuda(tmp_path):
    overrides = ["env.max_steps=32", "eval.oracle=false", "outputs.path_steps=32", "device=cuda"]
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        smoke = [o for o in SMOKE if not o.startswith(("eval.steps", "outputs.path_steps"))]
        cfg = compose(config_name="marl_warehouse", overrides=[*smoke, f"run_dir={tmp_path / 'run'}", *overrides])
    metrics = _recipe("marl_warehouse").train(cfg)
    assert metrics["frames"] == 256 and metrics["final"]["episodes"] == 4


@CUDA
def test_worker_processes_collect_on_cuda():
    cfg = EnvConfig(world="goal", task="goal", reward_mode="accepting", history=None)
    model, _, ldgba = task_world(cfg)
    envs = EnvFactory(partial(make_task_env, cfg, model, ldgba, max_steps=50, device="cuda"), num_envs=4, seed=0)
    actor = make_q_actor("mlp", envs()).to("cuda")
    policy = TensorDictSequential(actor, make_egreedy_module(actor).to("cuda"))
    collector = make_collector(envs, policy, CollectorConfig(kind="multi_sync", workers=2, frames_per_batch=64),
                               device="cuda")  # fmt: skip
    try:
        batch = next(iter(collector))
    finally:
        collector.shutdown()
    assert batch.batch_size == torch.Size([4, 16]) and batch["action"].device.type == "cuda"
