"""The collectors of collector.kind: the workers run the trainer's current weights and ε, each worker its own
seeds, batches shaped as the sync collector's; bad combinations are refused."""

from __future__ import annotations

import importlib.util
from functools import partial

import pytest
import torch
from tensordict.nn import TensorDictSequential

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import make_egreedy_module, make_q_actor
from torchrl_ltl.training import (
    CollectorConfig,
    DQNConfig,
    EnvConfig,
    EnvFactory,
    EpsilonSchedule,
    as_env_time,
    load_config,
    make_collector,
    make_task_env,
    task_world,
    worker_seeds,
)

NUM_ENVS, STEPS = 4, 16
RAY = pytest.param(
    "ray", marks=pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason='needs pip install -e ".[ray]"')
)


@pytest.fixture(scope="module")
def envs():
    cfg = EnvConfig(world="goal", task="goal", reward_mode="accepting", history=None)
    model, _, ldgba = task_world(cfg)
    return EnvFactory(partial(make_task_env, cfg, model, ldgba, max_steps=50), num_envs=NUM_ENVS, seed=3)


def _non_greedy(batch) -> float:
    """The share of the batch's actions that are not the greedy ones (ε-greedy moves that changed the action)."""
    masked = batch["action_value"].masked_fill(~batch["action_mask"], float("-inf"))
    return (batch["action"] != masked.argmax(-1)).float().mean().item()


@pytest.mark.parametrize("kind", ["multi_sync", "multi_async", RAY])
def test_workers_run_the_trainers_weights_and_epsilon(envs, kind):
    actor = make_q_actor("mlp", envs())
    egreedy = make_egreedy_module(actor, eps_init=1.0, eps_end=0.0)
    schedule = EpsilonSchedule("linear", eps_init=1.0, eps_end=0.0, annealing_frames=1000)
    cfg = CollectorConfig(kind=kind, workers=2, frames_per_batch=NUM_ENVS * STEPS)
    collector = make_collector(envs, TensorDictSequential(actor, egreedy), cfg)
    # A batch already in flight when the trainer updates is collected with the weights before. Synchronous
    # collectors have none; an asynchronous worker may have one queued and one under way, so up to two per
    # worker come before the new weights must show (each batch is collected with one version of the weights).
    stale = 2 * cfg.workers if kind == "multi_async" else 0
    try:
        collector.update_policy_weights_()  # as the Trainer does before its first batch
        batches = iter(collector)
        first = as_env_time(next(batches))
        assert first.batch_size == (torch.Size([2, 32]) if kind == "multi_async" else torch.Size([NUM_ENVS, STEPS]))
        assert _non_greedy(first) > 0.5  # ε = 1: uniform among the allowed actions (2 to 4 of them)

        # The trainer's step: new weights (a changed last layer) and ε = 0, then sent to the workers.
        assert schedule.apply(egreedy, frames=1000, episodes=0) == 0.0
        with torch.no_grad():
            for parameter in actor.parameters():
                parameter.add_(torch.randn_like(parameter))
        collector.update_policy_weights_()
        batch = as_env_time(next(batches))
        for _ in range(stale):
            if _non_greedy(batch) == 0.0:
                break
            batch = as_env_time(next(batches))
        assert _non_greedy(batch) == 0.0
        # The Q-values the workers acted on are the trainer's new network's, not the old one's.
        recomputed = actor(batch.select(*actor.in_keys, "action_mask").clone())["action_value"]
        torch.testing.assert_close(batch["action_value"], recomputed)
    finally:
        collector.shutdown()


def test_each_worker_explores_with_its_own_seed(envs):
    # Spawned workers all start from torch's one default seed: without their own, both would draw the same
    # ε-moves and the same env randomness. Two workers of two envs: compare the halves of the batch.
    actor = make_q_actor("mlp", envs())
    egreedy = make_egreedy_module(actor, eps_init=1.0, eps_end=1.0)
    cfg = CollectorConfig(kind="multi_sync", workers=2, frames_per_batch=NUM_ENVS * STEPS)
    collector = make_collector(envs, TensorDictSequential(actor, egreedy), cfg)
    try:
        batch = next(iter(collector))
    finally:
        collector.shutdown()
    assert not torch.equal(batch["action"][:2], batch["action"][2:])
    assert [w.seed for w in envs.workers(2)] == worker_seeds(3, 2) and len(set(worker_seeds(3, 2))) == 2


def test_an_env_instance_is_for_the_sync_collector_only(envs):
    actor = make_q_actor("mlp", envs())
    with pytest.raises(ConfigError, match="collector.kind=multi_sync builds its envs in worker processes"):
        make_collector(envs(), actor, CollectorConfig(kind="multi_sync", workers=2, frames_per_batch=64))
    collector = make_collector(envs, actor, CollectorConfig(frames_per_batch=64))  # sync builds it from the factory
    assert next(iter(collector)).batch_size == torch.Size([NUM_ENVS, 16])
    collector.shutdown()


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"collector": {"workers": 2}}, r"collector\.workers=2 with collector\.kind=sync"),
        ({"collector": {"kind": "multi_sync", "ray_address": "auto"}}, r"collector\.ray_address='auto' with .*=ray"),
        ({"collector": {"kind": "multi_sync", "workers": 3}}, r"env\.num_envs=64 is not a multiple of .*workers=3"),
        ({"collector": {"kind": "multi_async", "workers": 2}, "loss": {"n_steps": 3}}, r"loss\.n_steps=3 with .*async"),
    ],
)
def test_bad_collector_settings_are_refused(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config(overrides, DQNConfig)


def test_ray_without_ray_says_how_to_install_it(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    with pytest.raises(ConfigError, match=r'collector\.kind=ray but Ray is not installed.*pip install -e "\.\[ray\]"'):
        load_config({"collector": {"kind": "ray", "workers": 2}}, DQNConfig)


def test_make_collector_checks_its_settings(envs):
    with pytest.raises(ConfigError, match=r"collector\.workers=2 with collector\.kind=sync"):
        make_collector(envs, make_q_actor("mlp", envs()), CollectorConfig(workers=2, frames_per_batch=64))
