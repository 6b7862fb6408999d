"""Training frames per second of the DQN recipe's loop with its envs stepped by 1 or 2 collector workers.

Usage:
    python benchmarks/training_throughput.py [--config quickstart] [--kinds sync multi_sync multi_async ray]
        [--workers 2] [--batches 10] [--warmup 2] [--rounds 3] [--output results/training_throughput.json]

Builds, for each collector kind, what ``recipes/dqn.py`` builds from the experiment config (its envs, Q-network,
ε-greedy policy, replay buffer, learner, and the collector of ``collector.kind``: ``sync`` with one worker, the
others with ``--workers``), then times the loop of :class:`~torchrl_ltl.training.Trainer` per batch: collect,
store, set ε, ``optim.updates_per_batch`` updates, send the weights to the workers, once the replay buffer holds
``buffer.learning_starts`` frames (collected before any timing). Every stack is built first
(worker processes and Ray actors wait while another kind is timed), then the kinds are timed in turn for
``--rounds`` rounds, each timing after ``--warmup`` untimed batches, so each ratio to ``sync`` is measured in the
same run on the same, possibly busy, machine. ``ray`` is left out when Ray is not installed. Prints a table;
writes the medians, every round and the load average to ``--output``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from tensordict.nn import TensorDictSequential

from torchrl_ltl.modules import make_egreedy_module, make_q_actor
from torchrl_ltl.training import (
    DQNConfig,
    DQNLearner,
    EnvFactory,
    as_env_time,
    load_config,
    make_collector,
    make_replay_buffer,
    make_schedule,
    make_task_env,
    run_length,
    task_world,
)

ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = ROOT / "recipes" / "config"


class Stack:
    """One kind's recipe pieces, and the loop of the Trainer over them."""

    def __init__(self, config: DQNConfig) -> None:
        torch.manual_seed(config.seed)
        model, setting, ldgba = task_world(config.env)
        config.loss.gamma = config.loss.discount(setting.gamma)
        max_steps = config.env.max_steps or setting.max_steps
        envs = EnvFactory(partial(make_task_env, config.env, model, ldgba, max_steps=max_steps),
                          num_envs=config.env.num_envs, seed=config.seed, episode_return="reward")  # fmt: skip
        env = envs()
        self.actor = make_q_actor(str(config.network.kind), env, **config.network.sizes())
        self.egreedy = make_egreedy_module(self.actor)
        self.schedule = make_schedule(config.exploration, total_frames=run_length(config), max_steps=max_steps)
        obs_keys = [*self.actor.in_keys, "action_mask"]
        keys = [*obs_keys, "action", *[("next", k) for k in [*obs_keys, "reward", "done", "terminated", "truncated"]]]
        self.buffer, self.store = make_replay_buffer(config.buffer, keys=keys, n_steps=config.loss.n_steps,
                                                     gamma=config.loss.gamma)  # fmt: skip
        self.learner = DQNLearner(self.actor, config.loss, config.optim)
        self.collector = make_collector(envs, TensorDictSequential(self.actor, self.egreedy), config.collector, env=env)
        self.remote = str(config.collector.kind) != "sync"
        self.updates = config.optim.updates_per_batch
        self.learning_starts = max(config.buffer.learning_starts, config.buffer.batch_size)
        self.frames = 0
        self.batches = iter(self.collector)
        while len(self.buffer) < self.learning_starts:  # time the loop with its updates, as most of a run is
            self.step()

    def step(self) -> int:
        """One batch of the training loop; returns its frames."""
        batch = as_env_time(next(self.batches))
        self.frames += batch.numel()
        self.buffer.extend(self.store(batch))
        self.schedule.apply(self.egreedy, self.frames, 0)
        if len(self.buffer) >= self.learning_starts:
            for _ in range(self.updates):
                self.learner.update(self.buffer.sample())
        if self.remote:
            self.collector.update_policy_weights_()
        return batch.numel()

    def frames_per_second(self, batches: int, warmup: int) -> float:
        """Frames per second over ``batches`` batches after ``warmup`` untimed ones: asynchronous workers go on
        collecting while another kind is timed, and the batches they hold would come for free."""
        for _ in range(warmup):
            self.step()
        start, frames = time.perf_counter(), sum(self.step() for _ in range(batches))
        return frames / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="quickstart")
    parser.add_argument("--kinds", nargs="+", default=["sync", "multi_sync", "multi_async", "ray"])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--batches", type=int, default=10, help="timed batches per kind and round")
    parser.add_argument("--warmup", type=int, default=2, help="untimed batches before each timing (at least --workers)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--output", default=str(ROOT / "results" / "training_throughput.json"))
    args = parser.parse_args()
    kinds = [k for k in args.kinds if k != "ray" or importlib.util.find_spec("ray") is not None]
    if kinds != args.kinds:
        print('ray is not installed (pip install -e ".[ray]"): left out')
    # multi_async needs one-step returns (its batches interleave the workers' envs): every kind gets them.
    common = ["loss.n_steps=1", "logger.backend=none"]
    load = [os.getloadavg()]
    stacks = {}
    for kind in kinds:
        workers = 1 if kind == "sync" else args.workers
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
            cfg = compose(config_name=args.config,
                          overrides=[*common, f"collector.kind={kind}", f"collector.workers={workers}"])  # fmt: skip
        config = load_config(cfg, DQNConfig)
        torch.set_num_threads(config.threads)
        stacks[kind] = Stack(config)
    rounds: dict[str, list[float]] = {kind: [] for kind in kinds}
    for _ in range(args.rounds):
        for kind, stack in stacks.items():
            rounds[kind].append(stack.frames_per_second(args.batches, max(args.warmup, args.workers)))
    for stack in stacks.values():
        stack.collector.shutdown()
    load.append(os.getloadavg())

    median = {kind: float(np.median(values)) for kind, values in rounds.items()}
    base = median.get("sync")
    print(f"\n{args.config}: {config.env.num_envs} envs, {config.collector.frames_per_batch} frames and "
          f"{config.optim.updates_per_batch} updates per batch; median of {args.rounds} rounds of {args.batches} "
          f"batches; load average {load[0][0]:.1f} -> {load[1][0]:.1f} on {os.cpu_count()} CPUs")  # fmt: skip
    print("| collector | workers | training frames/s | ratio to sync |")
    print("|---|---|---|---|")
    for kind in kinds:
        ratio = "-" if base is None else f"{median[kind] / base:.2f}"
        print(f"| {kind} | {1 if kind == 'sync' else args.workers} | {median[kind]:,.0f} | {ratio} |")
    result = {
        "command": " ".join([Path(sys.argv[0]).as_posix(), *sys.argv[1:]]),
        "config": args.config, "num_envs": config.env.num_envs, "frames_per_batch": config.collector.frames_per_batch,
        "updates_per_batch": config.optim.updates_per_batch, "workers": args.workers, "batches": args.batches,
        "rounds": rounds, "median_frames_per_second": median,
        "ratio_to_sync": None if base is None else {kind: value / base for kind, value in median.items()},
        "loadavg_before": load[0], "loadavg_after": load[1], "cpus": os.cpu_count(),
    }  # fmt: skip
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(result, indent=1))
    print(f"written to {output}")


if __name__ == "__main__":
    main()
