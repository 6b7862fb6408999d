"""Starting a training run: threads, device, seeds, the run folder, and what resuming it means."""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from .._checks import check_device
from ..errors import ConfigError
from .checkpoint import RunCheckpoint
from .configs import ExperimentConfig
from .seeding import seed_everything
from .validation import config_dict, flatten

__all__ = ["RunStart", "exit_code", "report", "start_run"]


@dataclass(frozen=True)
class RunStart:
    """A started run: its folder, the checkpoint it resumes from (if any), its config record and start time."""

    run_dir: Path
    resume_from: Path | None
    record: dict[str, Any]  # the config as plain data (metrics.json, the checkpoint, the logger's hparams)
    started: float  # time.perf_counter() when the run started: wall times include the setup
    changes: dict[str, list[Any]] | None = None  # on resume, the settings changed since the checkpoint: [old, new]


def start_run(config: ExperimentConfig) -> RunStart:
    """Set threads and seeds, check the device and the run folder, and find the checkpoint to resume from.

    Raises:
        ConfigError: an unusable device; ``resume=false`` over an existing checkpoint; ``resume=true`` with no
            usable checkpoint, with a changed setting the saved run cannot take (network, env, buffer size...),
            or asking for a replay buffer the checkpoint does not have; an unwritable run folder.
    """
    started = time.perf_counter()
    torch.set_num_threads(config.threads)
    check_device(config.device)
    run_dir, record = Path(config.run_dir), config_dict(config)
    resume_from, changes = None, None
    if config.resume:
        resume_from = RunCheckpoint.newest_usable(run_dir, replay_buffer=config.checkpoint.replay_buffer)
        changes = _check_resume(RunCheckpoint.read(resume_from, "config"), record, config)
        components = RunCheckpoint.read_manifest(resume_from)["components"]
        if config.checkpoint.replay_buffer and "replay_buffer" not in components:
            raise ConfigError(
                f"checkpoint.replay_buffer=true but {resume_from} was saved without the replay buffer; resume with "
                "checkpoint.replay_buffer=false to continue with an empty buffer."
            )
    elif RunCheckpoint.exists(run_dir):
        raise ConfigError(
            f"resume=false but {str(run_dir)!r} holds a checkpoint; pass resume=true to continue that run, or choose "
            "another run_dir (or seed) for a new one."
        )
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / ".write-test").touch()
        (run_dir / ".write-test").unlink()
    except OSError as error:
        raise ConfigError(
            f"run_dir={str(run_dir)!r} cannot be written ({error.strerror}); choose another run_dir."
        ) from None
    seed_everything(config.seed)
    return RunStart(run_dir=run_dir, resume_from=resume_from, record=record, started=started, changes=changes)


def report(metrics: Mapping[str, Any], keys: Sequence[str]) -> int:
    """Print a run's one-line JSON summary (``keys`` of its final evaluation); return the exit status.

    A run stopped by a signal prints nothing more and exits with ``128 + signal number``.
    """
    if "signal" in metrics:
        return exit_code(metrics["signal"])
    final = metrics["final"] or (metrics["evaluations"] or [{}])[-1]
    summary = {k: metrics[k] for k in ("name", "seed", "frames")} | {
        "train_seconds": round(metrics["train_seconds"], 1)
    }
    print(json.dumps(summary | {k: final.get(k) for k in keys}))
    return 0


def exit_code(signal_name: str | None) -> int:
    """The process exit status of a run: 0, or 128 + the signal's number when a signal stopped it.

    Examples:
        >>> exit_code(None), exit_code("SIGTERM")
        (0, 143)
    """
    return 0 if signal_name is None else 128 + int(getattr(signal, signal_name))


def _check_resume(saved: Mapping[str, Any], current: Mapping[str, Any], config: ExperimentConfig) -> dict[str, list]:
    """The settings changed since the checkpoint, if the run may take them (see ``ExperimentConfig``)."""
    changed = {key: [old, new] for key, (old, new) in _diff(flatten(saved), flatten(current)).items()}

    def among(key: str, prefixes: Iterable[str]) -> bool:
        return any(key == p or key.startswith(f"{p}.") for p in prefixes)

    frozen = [key for key in changed if among(key, config.frozen_on_resume)]
    guarded = [key for key in changed if not among(key, (*config.frozen_on_resume, *config.free_on_resume))]

    def listing(keys: Iterable[str]) -> str:
        return ", ".join(f"{key}: {changed[key][0]!r} -> {changed[key][1]!r}" for key in keys)

    if frozen:
        raise ConfigError(
            f"resume=true with changed settings the saved run cannot take ({listing(frozen)}); resume with the run's "
            "own values, or start a new run (another run_dir or seed)."
        )
    if guarded and not config.resume_changes:
        raise ConfigError(
            f"resume=true with changed learning settings ({listing(guarded)}); the resumed run would not be the one "
            "that was interrupted. Resume with the run's own values, or pass resume_changes=true to apply them from "
            "here on (they are recorded in metrics.json)."
        )
    changed = {key: value for key, value in changed.items() if key not in ("resume", "resume_changes")}
    if changed:
        print(f"resuming with changed settings, applied from here on: {listing(changed)}")
    return changed


def _diff(old: Mapping[str, Any], new: Mapping[str, Any]) -> dict[str, tuple[Any, Any]]:
    return {key: (old.get(key), new.get(key)) for key in sorted(set(old) | set(new)) if old.get(key) != new.get(key)}
