"""Cost of the DQN recipe's two hot paths per torch thread count: one collector batch and one gradient step.

Usage:
    python benchmarks/dqn_step_cost.py [--config task2_static_q] [--threads 1 2] [--batches 30] [--updates 50]

Builds the recipe's env, Q-network, collector, replay buffer and loss from the experiment config (with its
defaults: 64 envs, 512 frames per batch, batches of 256), then times, per thread count, the mean wall
time of a collector batch (env steps, transforms and the ε-greedy policy) and of one update (sample,
loss, backward, clipping, Adam, target update) after a warm-up. This is why the recipe defaults to
``threads=1``: the tensors are small, and a second intra-op thread only adds synchronisation — a lot of
it when the cores are shared with other processes.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from tensordict.nn import TensorDictSequential

from torchrl_ltl.modules import make_egreedy_module, make_q_actor
from torchrl_ltl.training import (
    DQNConfig,
    DQNLearner,
    ReplayConfig,
    load_config,
    make_collector,
    make_replay_buffer,
    make_task_env,
    task_world,
)

CONFIG_DIR = Path(__file__).resolve().parents[1] / "recipes" / "config"


def measure(config: DQNConfig, threads: int, batches: int, updates: int) -> tuple[float, float]:
    """Mean seconds of one collector batch and of one update, built as ``recipes/dqn.py`` builds them."""
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    model, setting, ldgba = task_world(config.env)
    config.loss.gamma = config.loss.gamma or setting.gamma
    max_steps = config.env.max_steps or setting.max_steps
    env = make_task_env(config.env, model, ldgba, num_envs=config.env.num_envs, max_steps=max_steps, seed=0)
    actor = make_q_actor(str(config.network.kind), env, **config.network.sizes())
    policy = TensorDictSequential(actor, make_egreedy_module(actor, eps_init=0.5, eps_end=0.5))
    collector = make_collector(env, policy, config.collector)
    obs_keys = [*actor.in_keys, "action_mask"]
    keys = [*obs_keys, "action", *[("next", k) for k in [*obs_keys, "reward", "done", "terminated", "truncated"]]]
    replay = ReplayConfig(size=100_000, batch_size=config.buffer.batch_size, learning_starts=0)
    buffer, store = make_replay_buffer(replay, keys=keys, n_steps=config.loss.n_steps, gamma=config.loss.gamma)
    learner = DQNLearner(actor, config.loss, config.optim)
    iterator = iter(collector)
    for _ in range(5):  # warm-up, and enough data to sample from
        buffer.extend(store(next(iterator)))
    start = time.perf_counter()
    for _ in range(batches):
        buffer.extend(store(next(iterator)))
    per_batch = (time.perf_counter() - start) / batches
    collector.shutdown()
    for _ in range(5):
        learner.update(buffer.sample())
    start = time.perf_counter()
    for _ in range(updates):
        learner.update(buffer.sample())
    return per_batch, (time.perf_counter() - start) / updates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="task2_static_q")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--batches", type=int, default=30)
    parser.add_argument("--updates", type=int, default=50)
    args = parser.parse_args()
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name=args.config)
    frames, batch = cfg.collector.frames_per_batch, cfg.buffer.batch_size
    print(f"| threads | collector batch ({frames} frames) | update (batch {batch}) |")
    print("|---|---|---|")
    for threads in args.threads:
        per_batch, per_update = measure(load_config(cfg, DQNConfig), threads, args.batches, args.updates)
        print(f"| {threads} | {per_batch * 1e3:.1f} ms | {per_update * 1e3:.1f} ms |")


if __name__ == "__main__":
    main()
