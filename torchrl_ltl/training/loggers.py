"""The run's logger: a TorchRL logger (W&B, offline without credentials, or CSV) and a record of what it got.

:class:`RunLogger` forwards scalars, figures and model files to TorchRL's :class:`~torchrl.record.loggers.WandbLogger`
or :class:`~torchrl.record.loggers.CSVLogger` and keeps every scalar row it logged. The record goes into the
run's checkpoints, so a resumed run continues the same log without a gap or a duplicated row: the CSV files
are rewritten from it, and an offline W&B run (which W&B itself cannot resume) is replaced by one with the
same id that replays the record first, so ``wandb sync`` uploads one complete run. An online W&B run
resumes natively (same id).
"""

from __future__ import annotations

import netrc
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np
from torchrl.record.loggers import CSVLogger, Logger, WandbLogger

from ..errors import ConfigError

__all__ = ["LOGGER_BACKENDS", "WANDB_MODES", "RunLogger", "wandb_credentials_available", "wandb_offline"]

#: ``"wandb"`` (default of the recipes), ``"csv"`` (files under the run folder) or ``"none"``.
LOGGER_BACKENDS = ("wandb", "csv", "none")
#: W&B modes: ``"auto"`` (offline without credentials), ``"offline"``, ``"online"``.
WANDB_MODES = ("auto", "offline", "online")

_OFFLINE_ENV = ("offline", "dryrun")


def wandb_credentials_available() -> bool:
    """Whether W&B can log in: ``WANDB_API_KEY`` is set or the netrc file has the W&B host."""
    if os.environ.get("WANDB_API_KEY"):
        return True
    host = urlparse(os.environ.get("WANDB_BASE_URL", "https://api.wandb.ai")).hostname
    try:
        return netrc.netrc(os.environ.get("NETRC")).authenticators(host) is not None
    except (OSError, netrc.NetrcParseError):
        return False


def wandb_offline(mode: str = "auto") -> bool:
    """Whether a W&B run of ``mode`` (:data:`WANDB_MODES`) logs offline.

    ``"auto"``: offline when ``WANDB_MODE`` says so (``offline`` / ``dryrun``) or when no credentials are
    configured (:func:`wandb_credentials_available`), so a run never fails for want of an account; its
    folder can be uploaded later with ``wandb sync``.

    Examples:
        >>> wandb_offline("offline"), wandb_offline("online")
        (True, False)
    """
    if mode not in WANDB_MODES:
        raise ConfigError(f"logger.mode={mode!r}: expected one of {list(WANDB_MODES)}.")
    if mode == "auto":
        return os.environ.get("WANDB_MODE", "").lower() in _OFFLINE_ENV or not wandb_credentials_available()
    return mode == "offline"


class RunLogger:
    """A TorchRL logger for one run, with the record of every scalar row it logged.

    Args:
        backend: ``"wandb"``, ``"csv"`` or ``"none"`` (:data:`LOGGER_BACKENDS`; ``"none"`` keeps the record only).
        exp_name: the run's name.
        log_dir: W&B's ``dir`` (the offline run lands in ``log_dir/wandb/offline-run-*``) or the CSV root
            (scalars in ``log_dir/<exp_name>/scalars/<name>.csv``).
        project: W&B project.
        mode: W&B mode (:func:`wandb_offline`).
        config: hyper-parameters to record, on a fresh run.
        state: a previous logger's :meth:`state_dict` (from a checkpoint): the run continues from it.

    Examples:
        >>> import tempfile
        >>> logger = RunLogger("csv", exp_name="demo", log_dir=tempfile.mkdtemp())
        >>> logger.log({"eval/ratio_to_oracle": 0.5}, step=100)
        >>> resumed = RunLogger("csv", exp_name="demo", log_dir=logger.log_dir, state=logger.state_dict())
        >>> resumed.rows
        [[100, {'eval/ratio_to_oracle': 0.5}]]
    """

    def __init__(
        self,
        backend: str,
        *,
        exp_name: str,
        log_dir: str | os.PathLike,
        project: str = "torchrl_ltl",
        mode: str = "auto",
        config: Mapping[str, Any] | None = None,
        state: Mapping[str, Any] | None = None,
    ) -> None:
        if backend not in LOGGER_BACKENDS:
            raise ConfigError(f"logger.backend={backend!r}: expected one of {list(LOGGER_BACKENDS)}.")
        if state is not None and state.get("backend", backend) != backend:
            raise ConfigError(
                f"logger.backend={backend!r}, but the run being resumed logged to {state['backend']!r}; resume "
                f"with logger.backend={state['backend']} (one run, one log)."
            )
        self.backend, self.exp_name, self.log_dir = backend, exp_name, Path(log_dir)
        self.rows: list[list[Any]] = [] if state is None else [list(row) for row in state["rows"]]
        self.logger: Logger | None = None
        if backend == "none":
            return
        self.log_dir.mkdir(parents=True, exist_ok=True)
        offline = backend == "csv" or wandb_offline(str(mode))
        if backend == "wandb":
            run_id = None if state is None else state.get("wandb_id")
            if run_id is not None and offline:
                _remove_offline_runs(self.log_dir, run_id)  # replaced below by one that replays the record
            self.logger = WandbLogger(exp_name, offline=offline, save_dir=str(self.log_dir), project=project, id=run_id)
        else:
            shutil.rmtree(self.log_dir / exp_name / "scalars", ignore_errors=True)  # rewritten from the record
            self.logger = CSVLogger(exp_name, log_dir=str(self.log_dir))
        replay = state is not None and offline  # a new log for the resumed run, its history first
        if config is not None and (state is None or replay):
            self.logger.log_hparams(dict(config))
        for step, metrics in self.rows if replay else ():
            self.logger.log_metrics(metrics, step=step)

    def log(self, metrics: Mapping[str, float], step: int) -> None:
        """Log scalars at ``step`` (frames) and add them to the record."""
        row = {name: float(value) for name, value in metrics.items()}
        self.rows.append([int(step), row])
        if self.logger is not None:
            self.logger.log_metrics(row, step=step)

    def log_figure(self, tag: str, figure, step: int) -> None:
        """Log a figure (a matplotlib ``Figure`` or an image file) as a W&B image; the run folder keeps the PNG."""
        if not isinstance(self.logger, WandbLogger):
            return
        import wandb

        if not isinstance(figure, (str, os.PathLike)):
            # Rendered here: wandb.Image would need pyplot, which the recipes' figures do not use.
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            canvas = FigureCanvasAgg(figure)
            canvas.draw()
            figure = np.asarray(canvas.buffer_rgba())[..., :3]
        image = wandb.Image(figure if isinstance(figure, np.ndarray) else str(figure))
        self.logger.log_metrics({tag: image}, step=step)

    def log_model(self, path: str | os.PathLike, name: str, metadata: Mapping | None = None) -> None:
        """Log the file at ``path`` as a W&B model artifact (``name`` sanitised); other backends keep the file."""
        if not isinstance(self.logger, WandbLogger):
            return
        import wandb

        safe = "".join(c if c.isalnum() or c in "-_." else "-" for c in name)
        artifact = wandb.Artifact(safe, type="model", metadata=dict(metadata or {}))
        artifact.add_file(str(path))
        self.logger.experiment.log_artifact(artifact)

    def state_dict(self) -> dict[str, Any]:
        """What a resumed run needs (JSON-able): the backend, the W&B run id and the record."""
        state: dict[str, Any] = {"backend": self.backend, "rows": [list(row) for row in self.rows]}
        if isinstance(self.logger, WandbLogger):
            state["wandb_id"] = self.logger.experiment.id
        return state

    def close(self) -> None:
        if self.logger is not None:
            self.logger.shutdown()


def _remove_offline_runs(log_dir: Path, run_id: str) -> None:
    for folder in (log_dir / "wandb").glob(f"offline-run-*-{run_id}"):
        shutil.rmtree(folder, ignore_errors=True)
