"""Who steps the training envs: TorchRL's collectors in this process, in worker processes or in Ray actors.

Every kind yields batches of the same shape, ``[env.num_envs, steps]`` with ``collector.frames_per_batch``
frames (``multi_async`` yields one worker's ``[env.num_envs / workers, steps]`` of as many frames): the workers
share the run's envs out evenly, each built in its own process by an :class:`EnvFactory` with its own seed.
The policy the workers run is the trainer's: :class:`~torchrl_ltl.training.Trainer` sends its weights and
buffers (ε of the ``EGreedyModule`` among them) after every batch's updates.
"""

from __future__ import annotations

import random
import signal
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from datetime import timedelta
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import BaseCollector, Collector, MultiAsyncCollector, MultiSyncCollector
from torchrl.envs import EnvBase, RewardSum, TransformedEnv
from torchrl.weight_update import SharedMemWeightSyncScheme

from ..errors import ConfigError

if TYPE_CHECKING:
    from .configs import CollectorConfig

__all__ = ["COLLECTOR_KINDS", "CollectorState", "EnvFactory", "as_env_time", "make_collector", "worker_seeds"]

#: ``collector.kind``: ``"sync"`` (TorchRL's :class:`~torchrl.collectors.Collector`, in this process),
#: ``"multi_sync"`` / ``"multi_async"`` (:class:`~torchrl.collectors.MultiSyncCollector` /
#: :class:`~torchrl.collectors.MultiAsyncCollector`, worker processes), ``"ray"``
#: (:class:`~torchrl.collectors.distributed.RayCollector`, Ray actors, synchronous batches).
COLLECTOR_KINDS = ("sync", "multi_sync", "multi_async", "ray")

#: How long the trainer waits for each Ray actor to join the weight-sync process group.
RAY_JOIN_TIMEOUT = timedelta(minutes=10)

_SEED_MAX = 2**32  # NumPy's global generator takes 32-bit seeds


def worker_seeds(seed: int, workers: int) -> list[int]:
    """One seed per worker, drawn from the run's ``seed`` by NumPy's :class:`~numpy.random.SeedSequence`: the
    workers' streams are independent of each other and of the runs of the neighbouring seeds.

    Examples:
        >>> worker_seeds(0, 2) == worker_seeds(0, 2), len(set(worker_seeds(0, 4) + worker_seeds(1, 4)))
        (True, 8)
    """
    return [int(child.generate_state(1)[0]) for child in np.random.SeedSequence(seed).spawn(workers)]


@dataclass(frozen=True)
class EnvFactory:
    """A training env as a recipe that pickles: the multi-process and Ray collectors build it in each worker.

    Args:
        build: ``build(num_envs=..., seed=...) -> env``; a module-level function or a ``functools.partial`` of
            one with picklable arguments (the worlds and automata are), so that a spawned process can rebuild it.
        num_envs: envs stepped together.
        seed: seed of the env's generator.
        episode_return: a reward key whose per-episode sum goes to its sibling ``"episode_reward"``
            (:class:`~torchrl.envs.RewardSum`, the training curve); ``None``: no sum.
        worker: the env is built in a worker process, which then also seeds its global generators (torch,
            NumPy, Python) with ``seed`` (its ε-greedy draws come from them, and spawned workers would all start
            from torch's one default seed) and leaves SIGINT to the training process: a Ctrl-C reaches the
            whole process group, and the trainer stops the workers itself after its checkpoint.

    Examples:
        >>> from functools import partial
        >>> from torchrl_ltl.training import EnvConfig, make_task_env, task_world
        >>> cfg = EnvConfig(world="goal", task="goal", reward_mode="accepting", history=None)
        >>> model, setting, ldgba = task_world(cfg)
        >>> envs = EnvFactory(partial(make_task_env, cfg, model, ldgba, max_steps=50), num_envs=4, seed=0,
        ...                   episode_return="reward")
        >>> env = envs()
        >>> env.batch_size, "episode_reward" in env.observation_spec.keys()
        (torch.Size([4]), True)
        >>> [(w.num_envs, w.worker) for w in envs.workers(2)]
        [(2, True), (2, True)]
    """

    build: Callable[..., EnvBase]
    num_envs: int
    seed: int
    episode_return: Any = None
    worker: bool = False

    def __call__(self) -> EnvBase:
        if self.worker:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            torch.manual_seed(self.seed)
            np.random.seed(self.seed % _SEED_MAX)
            random.seed(self.seed)
        env = self.build(num_envs=self.num_envs, seed=self.seed)
        if self.episode_return is not None:
            key = self.episode_return
            out = "episode_reward" if isinstance(key, str) else (*key[:-1], "episode_reward")
            env = env if isinstance(env, TransformedEnv) else TransformedEnv(env)
            env.append_transform(RewardSum(in_keys=[key], out_keys=[out]))
        return env

    def workers(self, count: int) -> list[EnvFactory]:
        """The factories of ``count`` workers sharing these envs out evenly, each with its own seed."""
        if self.num_envs % count:
            raise ConfigError(
                f"env.num_envs={self.num_envs} is not a multiple of collector.workers={count}; each worker steps "
                "the same number of envs."
            )
        share = self.num_envs // count
        return [replace(self, num_envs=share, seed=seed, worker=True) for seed in worker_seeds(self.seed, count)]


def make_collector(
    envs: EnvFactory | EnvBase,
    policy: TensorDictModuleBase,
    cfg: CollectorConfig,
    *,
    device: torch.device | str = "cpu",
    env: EnvBase | None = None,
) -> BaseCollector:
    """TorchRL's collector of ``cfg.kind`` over ``envs``, running for as long as the loop asks (the loop stops
    at ``total_frames``, also after a resume).

    Args:
        envs: the training envs; an :class:`EnvFactory` (needed by every kind but ``sync``) or an env.
        policy: the exploring policy; the workers run copies that the collector's ``update_policy_weights_()``
            refreshes.
        cfg: ``collector.*``.
        device: where the envs and the policy run.
        env: ``sync`` only: an env already built from ``envs`` (e.g. the one the networks' shapes were read from),
            stepped instead of a new one.

    Raises:
        ConfigError: a kind with workers given an env instance rather than a factory; the settings that
            :meth:`CollectorConfig.check <torchrl_ltl.training.CollectorConfig.check>` refuses.
    """
    cfg.check("collector")
    kind = str(cfg.kind)
    if kind == "sync":
        env = env if env is not None else envs() if isinstance(envs, EnvFactory) else envs
        return Collector(env, policy, frames_per_batch=cfg.frames_per_batch, total_frames=-1, device=device,
                         auto_register_policy_transforms=False)  # fmt: skip
    if not isinstance(envs, EnvFactory):
        raise ConfigError(
            f"collector.kind={kind} builds its envs in worker processes: pass an EnvFactory (picklable) rather than "
            f"an env instance ({type(envs).__name__})."
        )
    factories = envs.workers(cfg.workers)
    # The training process keeps its own thread count (the collectors would otherwise lower it by the workers'),
    # and the workers keep a private copy of the weights that update_policy_weights_() refreshes between two
    # policy calls (atomic): reading the trainer's in place, an asynchronous worker's policy call could mix the
    # weights of two optimiser steps.
    common = {"frames_per_batch": cfg.frames_per_batch, "total_frames": -1, "device": device,
              "num_threads": torch.get_num_threads(), "auto_register_policy_transforms": False,
              "weight_sync_schemes": {"policy": SharedMemWeightSyncScheme(atomic=True)}}  # fmt: skip
    if kind == "multi_sync":
        # cat_results=0 puts the workers' envs side by side: [num_envs, steps], the sync collector's batches.
        return MultiSyncCollector(factories, policy, cat_results=0, **common)
    if kind == "multi_async":
        # A batch is one worker's, of frames_per_batch frames: one learner step per frames_per_batch frames, as sync.
        return MultiAsyncCollector(factories, policy, **common)
    if kind == "ray":
        return _ray_collector(factories, policy, cfg, device=torch.device(device))
    raise ConfigError(f"collector.kind={kind!r} is not one of {list(COLLECTOR_KINDS)}.")


def _ray_collector(
    factories: Sequence[EnvFactory], policy: TensorDictModuleBase, cfg: CollectorConfig, *, device: torch.device
) -> BaseCollector:
    import torchrl.weight_update._ray as ray_weight_sync
    from torchrl.collectors.distributed import RayCollector

    # TorchRL's weight sync waits 60 s for each Ray actor to join its process group; an actor that imports torch and
    # builds its envs on a busy machine can take longer (a DistStoreError after 60 s at a load of 5 on 2 cores),
    # so this process waits up to RAY_JOIN_TIMEOUT.
    if getattr(ray_weight_sync, "_DIST_TIMEOUT", None) is not None:
        ray_weight_sync._DIST_TIMEOUT = max(ray_weight_sync._DIST_TIMEOUT, RAY_JOIN_TIMEOUT)
    # No address: Ray starts on this machine with a CPU per worker (and stops with the collector).
    init = {"address": cfg.ray_address} if cfg.ray_address else {"num_cpus": cfg.workers, "include_dashboard": False}
    init["log_to_driver"] = False  # each actor prints its collector; errors still reach the driver from ray.get
    actor = {"num_cpus": 1, "num_gpus": 1 / cfg.workers if device.type == "cuda" else 0}
    # RayCollector reads total_frames=-1 as "none" rather than "unbounded": give it a bound never reached.
    return RayCollector(list(factories), policy, frames_per_batch=cfg.frames_per_batch, total_frames=sys.maxsize,
                        device=device, sync=True, ray_init_config=init, remote_configs=actor,
                        collector_kwargs={"auto_register_policy_transforms": False})  # fmt: skip


def as_env_time(batch: TensorDictBase) -> TensorDictBase:
    """A collector batch as ``[env, time]``: Ray stacks its actors' batches (``[worker, env, time]``).

    Examples:
        >>> from tensordict import TensorDict
        >>> as_env_time(TensorDict({"x": torch.zeros(2, 3, 5)}, [2, 3, 5])).batch_size
        torch.Size([6, 5])
    """
    return batch.reshape(-1, batch.shape[-1]) if batch.ndim > 2 else batch


class CollectorState:
    """A collector's in-flight state for a checkpoint.

    The ``sync`` collector's: the tensordict it carries into the next batch (each env's episode so far:
    observation window, histories, automaton state, episode return) and its env's world state and generator,
    so that a resumed run continues every episode exactly where it was. The workers of the other kinds keep
    theirs in other processes: nothing is saved, and a resumed run starts new episodes there (:attr:`exact`
    is then false).
    """

    def __init__(self, collector: BaseCollector) -> None:
        self.collector = collector
        self.exact = False  # whether load_state_dict restored the in-flight episodes

    def _world(self) -> EnvBase:
        env = self.collector.env
        return env.base_env if isinstance(env, TransformedEnv) else env

    def state_dict(self) -> dict[str, Any]:
        if not isinstance(self.collector, Collector):
            return {}
        # TorchRL keeps the carried tensordict in a private attribute and does not checkpoint it ("runtime
        # environment state is not generally serializable"); ours is, all tensors.
        return {"carrier": self.collector._carrier.state_dict(), "world": self._world().state_dict()}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.exact = isinstance(self.collector, Collector) and "carrier" in state
        if self.exact:
            self.collector._carrier.load_state_dict(state["carrier"], strict=False)  # adds the policy's outputs
            self._world().load_state_dict(state["world"])
