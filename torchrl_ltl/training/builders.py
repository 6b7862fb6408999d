"""From config sections to TorchRL parts: the ε schedule and the replay buffer (the collector: :mod:`.collectors`)."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, MultiStepTransform

from ..errors import ConfigError
from .configs import ExplorationConfig, ReplayConfig
from .exploration import EpsilonSchedule
from .n_step import TARGET_TERMINATED_KEY, NStepTermination
from .shaping import AutomatonShaping
from .sink_penalty import SinkPenalty

__all__ = ["annealing_frames", "make_replay_buffer", "make_schedule", "warn_if_short"]


def make_schedule(cfg: ExplorationConfig, *, total_frames: int, max_steps: int) -> EpsilonSchedule:
    """The ε schedule of a run of ``total_frames`` frames: the linear one anneals over
    ``annealing_fraction`` of the run unless ``annealing_frames`` is given; the exponential one decays over
    the run's ``total_frames / max_steps`` episodes.

    Examples:
        >>> from torchrl_ltl.training import ExplorationConfig
        >>> make_schedule(ExplorationConfig(), total_frames=300_000, max_steps=600).annealing_frames
        60000
    """
    frames = annealing_frames(cfg, total_frames)
    if cfg.schedule == "linear":
        warn_if_short("exploration.annealing_frames", frames, total_frames, "ε never reaches exploration.eps_end")
    return EpsilonSchedule(
        str(cfg.schedule),
        eps_init=cfg.eps_init,
        eps_end=cfg.eps_end,
        annealing_frames=frames,
        total_episodes=max(1, total_frames // max_steps),
        decay_rate=cfg.decay_rate,
    )


def annealing_frames(cfg: ExplorationConfig, total_frames: int) -> int:
    """Frames of the linear ε annealing in a run of ``total_frames``: ``annealing_frames`` if given, else the
    ``annealing_fraction`` of the run."""
    return cfg.annealing_frames or max(1, round(cfg.annealing_fraction * total_frames))


def warn_if_short(key: str, frames: int, total_frames: int, consequence: str) -> None:
    """Warn (once per key) that a run of ``total_frames`` is shorter than the ``frames`` a setting needs."""
    if frames > total_frames:
        warnings.warn(
            f"{key}={frames:,} exceeds collector.total_frames={total_frames:,}: {consequence}. Shorten {key} or "
            "give the run more frames.",
            UserWarning,
            stacklevel=2,
        )


def make_replay_buffer(
    cfg: ReplayConfig,
    *,
    keys: Sequence,
    n_steps: int = 1,
    gamma: float,
    reward_key: NestedKey = "reward",
    device: torch.device | str = "cpu",
    shaping: AutomatonShaping | None = None,
    sink_penalty: float = 0.0,
    sequence_length: int | None = None,
) -> tuple[TensorDictReplayBuffer, Callable[[TensorDictBase], TensorDictBase]]:
    """The replay buffer of ``keys`` and the function that turns a collector batch into what it stores.

    One-step transitions are stored flat; n-step returns (TorchRL's :class:`~torchrl.envs.MultiStepTransform`
    on the buffer, summing the ``("next", reward_key)`` entries: one per agent in the warehouse) need each env's
    row kept in time order, so the storage is then ``[time, env]``, and a sample whose n steps end in a
    termination is marked terminated (:class:`NStepTermination`). With
    ``shaping`` the automaton state is stored too and the samples are shaped (after the n-step sums); with
    ``sink_penalty`` the samples that enter the rejecting sink pay it (:class:`SinkPenalty`, after those).

    With ``sequence_length`` L (a recurrent network) each item is L consecutive steps of one env, cut from
    the ``[env, time]`` collector batch (whose steps per env L divides), and a sample is
    ``cfg.batch_size / L`` of them, ``[batch, L]``, for the network's sequence mode; ``cfg.size`` frames hold
    ``cfg.size / L`` sequences. A sequence may span episodes: ``"is_init"`` restarts the memory, and the
    memory over the ``"next"`` steps restarts where the root's does (TorchRL's convention for next values).

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl_ltl.training import ReplayConfig
        >>> buffer, store = make_replay_buffer(ReplayConfig(size=100, batch_size=4), keys=["x"], gamma=0.99)
        >>> batch = TensorDict({"x": torch.zeros(2, 8), "y": torch.ones(2, 8)}, [2, 8])
        >>> _ = buffer.extend(store(batch))
        >>> len(buffer), sorted(buffer.sample().keys())
        (16, ['index', 'x'])
    """
    multi_step = n_steps > 1
    if sequence_length is not None and multi_step:
        raise ConfigError(
            f"make_replay_buffer: n_steps={n_steps} with sequence_length={sequence_length}: use n_steps=1."
        )
    per_item = sequence_length or 1
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(max(1, cfg.size // per_item), ndim=2 if multi_step else 1, device=device),
        batch_size=max(1, cfg.batch_size // per_item),
        # The samples whose n steps end in a termination are marked terminated (NStepTermination).
        transform=Compose(MultiStepTransform(n_steps, gamma, reward_keys=[reward_key]), NStepTermination())
        if multi_step
        else None,
    )
    keys = list(keys)
    if shaping is not None:
        automaton = [shaping.q_key] + ([shaping.visited_key] if shaping.num_visited > 1 else [])
        keys += [k for key in automaton for k in (key, ("next", key)) if k not in keys]
        buffer.append_transform(shaping)
    if sink_penalty:
        buffer.append_transform(SinkPenalty(sink_penalty, gamma))

    def store(batch: TensorDictBase) -> TensorDictBase:
        selected = batch.select(*keys)
        if multi_step:
            selected.set(TARGET_TERMINATED_KEY, selected.get(("next", "terminated")).clone())
        if sequence_length is not None:
            return _sequences(selected, sequence_length)
        return selected if multi_step else selected.reshape(-1)

    return buffer, store


def _sequences(batch: TensorDictBase, length: int) -> TensorDictBase:
    """``[env, time]`` -> ``[env * time / length, length]``; the next steps' memory restarts where the root's does."""
    envs, steps = batch.shape
    if steps % length:
        raise ConfigError(
            f"a collector batch of {steps} steps per env cannot be cut into sequences of {length}; choose a "
            "buffer.sequence_length that divides collector.frames_per_batch / env.num_envs."
        )
    if "is_init" in batch.keys():
        batch.set(("next", "is_init"), batch.get(("next", "is_init")) | batch.get("is_init"))
    return batch.reshape(envs * (steps // length), length)
