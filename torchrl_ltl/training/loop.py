"""The one training loop of the recipes: collect, store, learn, log, evaluate, keep the best, checkpoint."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.checkpoint import StopOnSignal
from torchrl.collectors import BaseCollector, Collector
from torchrl.data import ReplayBuffer
from torchrl.modules import EGreedyModule
from tqdm import tqdm

from .builders import warn_if_short
from .checkpoint import RunCheckpoint, load_best_policy, save_best_policy
from .collectors import CollectorState, as_env_time
from .configs import ExperimentConfig
from .exploration import EpsilonSchedule
from .learner import DQNLearner, LearnerGroup
from .loggers import RunLogger
from .run import RunStart

__all__ = ["TrainResult", "Trainer", "describe", "flat_scalars"]


@dataclass
class TrainResult:
    """What a training run did (also in its checkpoints)."""

    progress: dict[str, Any]  # frames, episodes, updates, seconds (wall, across resumes), eval_seconds
    evaluations: list[dict[str, Any]]  # every evaluation, in order
    episode_returns: list[Any]  # every finished training episode's return (a list per agent for several)
    best: dict[str, Any] | None  # the evaluation of the best policy (saved in <run_dir>/best_policy)
    resumes: list[dict[str, Any]]  # each resume: the frames it continued from, the settings it changed
    stopped_early: bool  # eval.stop_ratio reached
    signal: str | None = None  # the signal that stopped the run (after a checkpoint), if one did
    train_seconds: float = 0.0


@dataclass
class Trainer:
    """The training loop shared by the recipes (single agent and warehouse).

    Each collector batch is counted (frames, finished episodes), stored, and followed by
    ``optim.updates_per_batch`` gradient steps of every learner on one replay sample; ε follows
    ``schedule`` as a function of the progress. Scalars are logged every ``logger.interval_frames``,
    evaluations run every ``eval.interval_frames`` and at the end (the best one's policy is saved to
    ``<run_dir>/best_policy``), checkpoints every ``checkpoint.interval_frames`` and at the end. All cadences
    are multiples of their interval, so a resumed run continues them exactly. SIGINT / SIGTERM stop the
    loop after the current batch with a checkpoint (a second signal interrupts at once).

    Args:
        config: the recipe's config.
        start: the started run (:func:`~torchrl_ltl.training.start_run`).
        collector, buffer, store: TorchRL's collector (:func:`~torchrl_ltl.training.make_collector`: in this
            process, worker processes or Ray actors), the replay buffer and what of a batch it stores. Workers
            get the policy's weights and buffers (ε included) after every batch's updates. Only the ``sync``
            collector resumes bit-exactly: the others' in-flight episodes live in their workers and are not in
            the checkpoint, so a resumed run starts new ones there (its ``resumes`` record says ``exact``).
        learners: the DQN learners, each updated on every sample.
        explorers: the ε-greedy modules the schedule drives.
        schedule: ε as a function of frames and episodes.
        total_frames: the run's length.
        evaluate: ``(episodes, seed) -> metrics`` of the greedy policy (``return_mean`` and ``score_key`` among
            them).
        score_key: the evaluation metric that ranks policies (``ratio_to_oracle``); ``return_mean`` when absent.
        describe: the evaluation metrics printed in one line after each evaluation (see :func:`describe`).
        best_policy: the module whose weights are the policy (saved when an evaluation beats the best).
        return_key: the per-episode return in the collector's batches (RewardSum's out_key, under ``"next"``).
    """

    config: ExperimentConfig
    start: RunStart
    collector: BaseCollector
    buffer: ReplayBuffer
    store: Callable[[TensorDictBase], TensorDictBase]
    learners: Sequence[DQNLearner]
    explorers: Sequence[EGreedyModule]
    schedule: EpsilonSchedule
    total_frames: int
    evaluate: Callable[[int, int], dict[str, Any]]
    score_key: str
    describe: Sequence[str]
    best_policy: torch.nn.Module
    return_key: Any = "episode_reward"
    progress: dict[str, Any] = field(
        default_factory=lambda: {"frames": 0, "episodes": 0, "updates": 0, "seconds": 0.0, "eval_seconds": 0.0}
    )
    history: dict[str, Any] = field(
        default_factory=lambda: {"evaluations": [], "episode_returns": [], "best": None, "window": None, "resumes": []}
    )

    def __post_init__(self) -> None:
        cfg = self.config
        warn_if_short("buffer.learning_starts", cfg.buffer.learning_starts, self.total_frames, "no update would run")
        self._logger_state: dict[str, Any] = {}
        self._collector_state = CollectorState(self.collector)
        self.checkpoints = RunCheckpoint(
            self.start.run_dir,
            components={
                "config": self.start.record,
                "progress": self.progress,
                "history": self.history,
                "learners": LearnerGroup(list(self.learners)),
                "collector": self._collector_state,
                "logger": self._logger_state,
            },
            replay_buffer=self.buffer if cfg.checkpoint.replay_buffer else None,
            keep_last=cfg.checkpoint.keep_last,
            resume_from=self.start.resume_from,
        )
        state = None
        if self.start.resume_from is not None:
            state = RunCheckpoint.read(self.start.resume_from, "logger")
            self.checkpoints.restore()  # learners, buffer, counters, histories and, last, the RNG state
            exact = self._collector_state.exact
            if not exact:
                print(f"collector.kind={cfg.collector.kind}: resuming the checkpoint's weights, replay buffer, "
                      "optimiser and counters with new episodes (not bit-exact: only collector.kind=sync carries "
                      "its in-flight episodes over)")  # fmt: skip
            self.history.setdefault("resumes", []).append({"frames": self.progress["frames"], "exact": exact,
                                                           "changes": self.start.changes or {}})  # fmt: skip
        self.logger = RunLogger(
            str(cfg.logger.backend),
            exp_name=f"{cfg.name}-seed{cfg.seed}",
            log_dir=self.start.run_dir / "logs",
            project=cfg.logger.project,
            mode=str(cfg.logger.mode),
            config=self.start.record,
            state=state,
        )
        self._seconds_before = self.progress["seconds"]
        self._remote = not isinstance(self.collector, Collector)

    # -------------------------------------------------------------------------------------------- state
    def elapsed(self) -> float:
        """Wall seconds of the run so far, setup and evaluations included, across resumes."""
        return self._seconds_before + time.perf_counter() - self.start.started

    def save_checkpoint(self) -> None:
        self.progress["seconds"] = self.elapsed()
        self._logger_state.clear()
        self._logger_state.update(self.logger.state_dict())
        self.checkpoints.save(self.progress["frames"])

    def run_evaluation(self, episodes: int, seed: int | None = None) -> dict[str, Any]:
        """Evaluate the greedy policy on ``episodes`` episodes of ``seed`` (``eval.seed`` by default); the result
        carries the progress."""
        before = time.perf_counter()
        metrics = self.evaluate(episodes, self.config.eval.seed if seed is None else seed)
        self.progress["eval_seconds"] += time.perf_counter() - before
        return {"frames": self.progress["frames"], "episodes_trained": self.progress["episodes"],
                "seconds": self.elapsed(), **metrics}  # fmt: skip

    def final_evaluation(self) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
        """The results number: ``eval.final_episodes`` held-out episodes (``eval.final_seed``) of the reported policy.

        With ``eval.final_policy=best`` the best evaluated weights (``best_policy/``) are loaded into the policy
        module, so the run reports, and ``model.pt`` then holds, the policy the evaluations chose rather than
        wherever training ended; the held-out episodes keep that choice from flattering it. Returns the
        reported policy's evaluation and the last weights' on the same episodes (``None`` when they are the
        same policy, or both ``None`` without a final evaluation); each names its ``policy`` and the frames
        of its weights (``policy_frames``).
        """
        cfg = self.config.eval
        if not cfg.final_episodes:
            return None, None
        last = self.run_evaluation(cfg.final_episodes, cfg.final_seed)
        last |= {"policy": "last", "policy_frames": self.progress["frames"], "seed": cfg.final_seed}
        best = self.history["best"]
        if str(cfg.final_policy) == "last" or best is None or best["frames"] == self.progress["frames"]:
            return last, None
        load_best_policy(self.start.run_dir, self.best_policy)
        final = self.run_evaluation(cfg.final_episodes, cfg.final_seed)
        return final | {"policy": "best", "policy_frames": best["frames"], "seed": cfg.final_seed}, last

    def score(self, evaluation: Mapping[str, Any]) -> float:
        value = evaluation.get(self.score_key)
        return float(evaluation["return_mean"] if value is None else value)

    # -------------------------------------------------------------------------------------------- loop
    def run(self) -> TrainResult:
        """Train until ``total_frames``, ``eval.stop_ratio`` or a signal; returns what the run did."""
        cfg, progress, history = self.config, self.progress, self.history
        every = _Cadence(progress["frames"])
        eps = self._set_epsilon()
        if self._remote:  # the workers were built before a resume restored the weights, and before ε was set
            self.collector.update_policy_weights_()
        # What the next training-scalar row averages; in the checkpoints, so a resumed run logs the same row.
        window = history["window"] = history["window"] or {"losses": [[] for _ in self.learners], "returns": []}
        stopped_early = False
        bar = tqdm(total=self.total_frames, initial=progress["frames"], unit="frame", dynamic_ncols=True,
                   disable=not cfg.logger.progress, desc=cfg.name)  # fmt: skip
        with StopOnSignal(
            on_request=lambda name: tqdm.write(f"{name}: stopping after this batch, with a checkpoint")
        ) as stop:
            batches = self.collector if progress["frames"] < self.total_frames else []  # a finished run resumed
            for batch in batches:
                batch = as_env_time(batch)
                progress["frames"] += batch.numel()
                finished = _finished_returns(batch, self.return_key)
                history["episode_returns"] += finished
                window["returns"] += finished
                progress["episodes"] += len(finished)
                self.buffer.extend(self.store(batch))
                eps = self._set_epsilon()
                stored_frames = len(self.buffer) * (cfg.sequence_length() or 1)  # items: sequences or frames
                if stored_frames >= max(cfg.buffer.learning_starts, cfg.buffer.batch_size):
                    for learner in self.learners:
                        learner.follow_schedule(progress["frames"], self.total_frames)
                    for _ in range(cfg.optim.updates_per_batch):
                        sample = self.buffer.sample()
                        for learner, losses in zip(self.learners, window["losses"], strict=True):
                            losses.append(float(learner.update(sample)))
                    progress["updates"] += cfg.optim.updates_per_batch
                if self._remote:  # the workers' policy copies take the new weights and ε
                    self.collector.update_policy_weights_()
                done = progress["frames"] >= self.total_frames

                if every.reached("log", progress["frames"], cfg.logger.interval_frames):
                    self.logger.log(self._train_scalars(eps, window), step=progress["frames"])
                    window["losses"], window["returns"] = [[] for _ in self.learners], []
                if every.reached("eval", progress["frames"], cfg.eval.interval_frames) or done:
                    evaluation = self.run_evaluation(cfg.eval.episodes)
                    history["evaluations"].append(evaluation)
                    self.logger.log(flat_scalars("eval", evaluation), step=progress["frames"])
                    tqdm.write(describe(evaluation, self.describe))
                    if history["best"] is None or self.score(evaluation) > self.score(history["best"]):
                        history["best"] = evaluation
                        save_best_policy(self.start.run_dir, self.best_policy, evaluation)
                    stopped_early = cfg.eval.stop_ratio is not None and self.score(evaluation) >= cfg.eval.stop_ratio
                interval = cfg.checkpoint.interval_frames
                if interval is not None and every.reached("checkpoint", progress["frames"], interval):
                    self.save_checkpoint()
                self._update_bar(bar, batch.numel(), eps)
                if done or stopped_early or stop.requested:
                    break
        bar.close()
        train_seconds = self.elapsed()
        self.save_checkpoint()  # the end of the run, or the point a signal stopped it (before the collector goes)
        self.collector.shutdown()
        if stop.requested:
            print(f"{stop.signal_name}: stopped at {progress['frames']:,} frames with a checkpoint in "
                  f"{self.checkpoints.directory}; continue with resume=true.")  # fmt: skip
        return TrainResult(
            progress=dict(progress, seconds=train_seconds),
            evaluations=history["evaluations"],
            episode_returns=history["episode_returns"],
            best=history["best"],
            resumes=history["resumes"],
            stopped_early=stopped_early,
            signal=stop.signal_name,
            train_seconds=train_seconds,
        )

    def finish(self, metrics: dict[str, Any], figures: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The run's end: each figure saved as ``<run_dir>/<name>.png`` and logged (``figures/<name>``), the final
        evaluation and ``model.pt`` (a W&B model artifact) logged, the logger closed, ``metrics.json`` written.
        Returns ``metrics``."""
        run_dir, frames = self.start.run_dir, self.progress["frames"]
        for name, figure in (figures or {}).items():
            figure.savefig(run_dir / f"{name}.png", dpi=120)
            self.logger.log_figure(f"figures/{name}", figure, step=frames)
        if metrics.get("final") is not None:
            self.logger.log(flat_scalars("final", metrics["final"]), step=frames)
        model = f"{metrics['name']}-seed{metrics['seed']}-model"
        self.logger.log_model(run_dir / "model.pt", model, metadata={"frames": frames})
        self.logger.close()
        (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=1))
        print(f"outputs in {run_dir}: metrics.json, model.pt, best_policy/, checkpoint/, figures, logs/")
        return metrics

    def _set_epsilon(self) -> float:
        for module in self.explorers:
            eps = self.schedule.apply(module, self.progress["frames"], self.progress["episodes"])
        return eps

    def _train_scalars(self, eps: float, window: Mapping[str, list]) -> dict[str, float]:
        progress = self.progress
        scalars = {"train/epsilon": eps, "train/episodes": progress["episodes"], "train/updates": progress["updates"],
                   "train/lr": self.config.optim.learning_rate(progress["frames"], self.total_frames),
                   "time/seconds": self.elapsed()}  # fmt: skip
        several = len(window["losses"]) > 1
        for i, losses in enumerate(window["losses"]):
            if losses:
                scalars[f"train/loss_{i}" if several else "train/loss"] = float(np.mean(losses))
        if window["returns"]:
            scalars |= flat_scalars("train", {"episode_reward": np.mean(window["returns"], axis=0).tolist()})
        return scalars

    def _update_bar(self, bar: tqdm, frames: int, eps: float) -> None:
        recent = self.history["episode_returns"][-10:]
        mean = np.mean(recent, axis=0).tolist() if recent else None
        reward = "-" if mean is None else "/".join(f"{r:.1f}" for r in np.atleast_1d(mean))
        best = self.history["best"]
        bar.update(frames)
        bar.set_postfix(reward=reward, eps=f"{eps:.3f}", best="-" if best is None else f"{self.score(best):.3f}")


class _Cadence:
    """Multiples of an interval in frames: a resumed run meets the same ones as an uninterrupted run."""

    def __init__(self, frames: int) -> None:
        self.frames = frames
        self.last: dict[str, int] = {}

    def reached(self, name: str, frames: int, interval: int) -> bool:
        last = self.last.setdefault(name, self.frames // interval)
        if frames // interval > last:
            self.last[name] = frames // interval
            return True
        return False


def _finished_returns(batch: TensorDictBase, key: Any) -> list[Any]:
    """The returns of the episodes that ended in ``batch`` ([env, time]), in the order they ended."""
    key = key if isinstance(key, tuple) else (key,)
    done = batch["next", "done"].squeeze(-1).T
    returns = batch.get(("next", *key)).squeeze(-1).transpose(0, 1)
    return returns[done].tolist()


def flat_scalars(prefix: str, metrics: Mapping[str, Any]) -> dict[str, float]:
    """Logger scalars of a metrics dict: numbers as ``<prefix>/<name>``, per-agent lists as ``<prefix>/<name>_<agent>``.

    Examples:
        >>> flat_scalars("eval", {"frames": 512, "return_mean": 3.5, "delivered": (1.0, 2.0), "note": "x"})
        {'eval/return_mean': 3.5, 'eval/delivered_0': 1.0, 'eval/delivered_1': 2.0}
    """
    out = {}
    for key, value in metrics.items():
        if isinstance(value, (list, tuple)):
            out |= {f"{prefix}/{key}_{i}": float(v) for i, v in enumerate(value)}
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and key != "frames":
            out[f"{prefix}/{key}"] = float(value)
    return out


def describe(evaluation: Mapping[str, Any], keys: Sequence[str]) -> str:
    """One line about an evaluation: its frames and seconds, then ``keys`` (per-agent values joined by ``/``).

    Examples:
        >>> describe({"frames": 512, "seconds": 3.2, "ratio_to_oracle": 0.91234, "delivered": [1.5, 2.0]},
        ...          ["ratio_to_oracle", "delivered", "trap_rate"])
        'eval frames=512 seconds=3 ratio_to_oracle=0.912 delivered=1.500/2.000 trap_rate=-'
    """

    def text(value: Any) -> str:
        if value is None:
            return "-"
        if isinstance(value, (list, tuple)):
            return "/".join(text(v) for v in value)
        if isinstance(value, float):
            return f"{value:.3f}" if abs(value) < 100 else f"{value:,.1f}"
        return str(value)

    items = " ".join(f"{key}={text(evaluation.get(key))}" for key in keys)
    return f"eval frames={evaluation['frames']} seconds={evaluation['seconds']:.0f} {items}"
