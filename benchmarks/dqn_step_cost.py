"""Cost of the DQN recipe's two hot paths per torch thread count: one collector batch and one gradient step.

Usage:
    python benchmarks/dqn_step_cost.py [--config task2_static_q] [--threads 1 2] [--batch-size 256]
        [--batches 30] [--updates 50] [--baseline dc43e14] [--rounds 3] [override ...]
    python benchmarks/dqn_step_cost.py --config office_task1_1dir --threads 1 network.kind=recurrent \
        collector.frames_per_batch=1024 loss.burn_in=4         # the recurrent network, 16-step sequences

Builds the recipe's env, Q-network (the dual LSTM over a window of 5 and a history of 3 on Task 2),
collector, replay buffer and loss from the experiment config (64 envs, 512 frames per batch, its n-step
returns and target updates, batches of ``--batch-size``), then times, per thread count, the mean wall time
of a collector batch (env steps, transforms and the ε-greedy policy) and of one update (sample, loss,
backward, clipping, Adam, target update) after a warm-up. Extra arguments are Hydra overrides of the config.

With ``--baseline <git revision>`` the same measurement of that revision of the project (checked out into a
temporary worktree, its own benchmark script run there with one thread) alternates with this one's for
``--rounds`` rounds, so both are measured in the same run on the same, possibly busy, machine; the medians
over rounds and their ratio are printed. One thread is the recipe's default (``threads=1``): the tensors are
small, and a second intra-op thread only adds synchronisation.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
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

ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = ROOT / "recipes" / "config"


def measure(config: DQNConfig, threads: int, batches: int, updates: int) -> tuple[float, float]:
    """Mean seconds of one collector batch and of one update, built as ``recipes/dqn.py`` builds them."""
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    model, setting, ldgba = task_world(config.env)
    config.loss.gamma = config.loss.discount(setting.gamma)
    max_steps = config.env.max_steps or setting.max_steps
    env = make_task_env(config.env, model, ldgba, num_envs=config.env.num_envs, max_steps=max_steps, seed=0,
                        memory=config.network.memory())  # fmt: skip
    actor = make_q_actor(str(config.network.kind), env, **config.network.sizes())
    policy = TensorDictSequential(actor, make_egreedy_module(actor, eps_init=0.5, eps_end=0.5))
    collector = make_collector(env, policy, config.collector)
    obs_keys = [*actor.in_keys, "action_mask"]
    keys = [*obs_keys, "action", *[("next", k) for k in [*obs_keys, "reward", "done", "terminated", "truncated"]]]
    replay = ReplayConfig(size=100_000, batch_size=config.buffer.batch_size, learning_starts=0)
    buffer, store = make_replay_buffer(replay, keys=keys, n_steps=config.loss.n_steps, gamma=config.loss.gamma,
                                       sequence_length=config.sequence_length())  # fmt: skip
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


def baseline_update_ms(revision: str, worktree: Path, args: argparse.Namespace) -> float:
    """One update's milliseconds on one thread, as the benchmark script of ``revision`` measures it."""
    command = [sys.executable, "benchmarks/dqn_step_cost.py", "--config", args.config, "--threads", "1",
               "--batches", str(args.batches), "--updates", str(args.updates)]  # fmt: skip
    env = dict(os.environ, PYTHONPATH=str(worktree))  # that revision's package, not the installed one
    output = subprocess.run(command, cwd=worktree, env=env, check=True, capture_output=True, text=True).stdout
    row = re.search(r"^\| 1 \| [\d.]+ ms \| ([\d.]+) ms \|$", output, flags=re.M)
    if row is None:
        raise SystemExit(f"no one-thread row in the output of {revision}'s benchmark:\n{output}")
    return float(row.group(1))


def compare(config: DQNConfig, args: argparse.Namespace) -> None:
    """Alternate this revision's one-thread update with ``args.baseline``'s; print medians and their ratio."""
    with tempfile.TemporaryDirectory() as tmp:
        worktree = Path(tmp) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(worktree), args.baseline], cwd=ROOT,
                       check=True)  # fmt: skip
        try:
            ours, theirs = [], []
            for round_ in range(args.rounds):
                ours.append(measure(config, 1, args.batches, args.updates)[1] * 1e3)
                theirs.append(baseline_update_ms(args.baseline, worktree, args))
                print(f"round {round_ + 1}: update {ours[-1]:.1f} ms, {args.baseline}: {theirs[-1]:.1f} ms")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(worktree)], cwd=ROOT, check=True)
    mine, base = float(np.median(ours)), float(np.median(theirs))
    print(
        f"\none update on one thread, median of {args.rounds} rounds: {mine:.1f} ms; {args.baseline}: {base:.1f} ms "
        f"(its own config's batch); ratio {mine / base:.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="task2_static_q")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--batches", type=int, default=30)
    parser.add_argument("--updates", type=int, default=50)
    parser.add_argument("--batch-size", type=int, default=256, help="frames per update (the config's: 512)")
    parser.add_argument("--baseline", default=None, help="a git revision to measure beside this one")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds with --baseline")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of the config (e.g. network.kind=recurrent)")
    args = parser.parse_args()
    if args.baseline and args.overrides:
        parser.error("--baseline measures the baseline's own config: drop the overrides")
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name=args.config, overrides=[f"buffer.batch_size={args.batch_size}", *args.overrides])
    frames, batch = cfg.collector.frames_per_batch, cfg.buffer.batch_size
    print(f"| threads | collector batch ({frames} frames) | update (batch {batch}) |")
    print("|---|---|---|")
    for threads in args.threads:
        per_batch, per_update = measure(load_config(cfg, DQNConfig), threads, args.batches, args.updates)
        print(f"| {threads} | {per_batch * 1e3:.1f} ms | {per_update * 1e3:.1f} ms |")
    if args.baseline:
        compare(load_config(cfg, DQNConfig), args)


if __name__ == "__main__":
    main()
