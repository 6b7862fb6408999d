"""A training run's checkpoints, on ``torchrl.checkpoint``: rotation, damage detection, the best policy.

The run folder holds ``checkpoint/checkpoint-<frames>/`` (TorchRL's :class:`~torchrl.checkpoint.Checkpoint`
directories, the newest ``keep_last`` kept by :class:`~torchrl.checkpoint.RunCheckpointer`) and
``best_policy/`` (the best evaluated policy). Each checkpoint is written to a staging folder and published
by a rename, so a crash while saving leaves the previous one whole; then ``checksums.json`` records the size
and SHA-256 of every file. Resuming takes the newest checkpoint whose files all match (or, without checksums,
all read back): a damaged one (a truncated, zeroed or missing file) is named in a warning and the one before
it is used; when none is usable the error names every damaged file and how to start fresh. Damaged data is
never loaded.

Components: the config, the progress counters and histories (JSON), the learners and the global RNG state
(``torch.save`` files, which fail loudly when truncated) and, optionally, the filled part of the replay
buffer (:class:`FilledReplayBufferAdapter`: compressed, only the rows written so far).
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
import zipfile
from collections.abc import Mapping
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase, is_tensor_collection
from torchrl.checkpoint import (
    Checkpoint,
    CheckpointAdapter,
    CheckpointError,
    CheckpointRotation,
    GlobalRNGState,
    JSONCheckpointAdapter,
    RunCheckpointer,
    StateDictCheckpointAdapter,
)
from torchrl.data import ReplayBuffer
from torchrl.envs import Compose, MultiStepTransform

from ..errors import ConfigError

__all__ = [
    "BEST_POLICY",
    "CHECKPOINT_DIR",
    "FilledReplayBufferAdapter",
    "RunCheckpoint",
    "load_best_policy",
    "save_best_policy",
]

#: Folders of the run folder: the rotated checkpoints, and the best evaluated policy.
CHECKPOINT_DIR = "checkpoint"
BEST_POLICY = "best_policy"
#: Each checkpoint's sizes and SHA-256 of its files, checked before anything is loaded.
CHECKSUMS = "checksums.json"

_TORCH_FILES = StateDictCheckpointAdapter(payload_format="torch")
_LOAD_ERRORS = (CheckpointError, OSError, RuntimeError, EOFError, ValueError, KeyError, TypeError, zipfile.BadZipFile)


class FilledReplayBufferAdapter(CheckpointAdapter):
    """Saves the rows of a replay buffer's storage written so far, compressed, with its writer's cursor.

    TorchRL's ``ReplayBuffer.dumps`` writes the storage at full capacity (a 500,000-frame buffer is hundreds
    of MB after a few thousand frames); this writes the filled part only, as ``numpy.savez_compressed`` (the
    recipes' observations are 0/1 features, which deflate well), and checks on load that every array is
    whole. Works for one-dimensional storages, for ``ndim=2`` ones (``[time, env]``, the n-step buffer) and for
    items with batch dims of their own (``[L]`` sequences).

    Examples:
        >>> import tempfile, torch
        >>> from pathlib import Path
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(1000))
        >>> _ = rb.extend(TensorDict({"x": torch.arange(4.0)}, [4]))
        >>> folder = Path(tempfile.mkdtemp())
        >>> FilledReplayBufferAdapter().save(rb, folder, args=(), kwargs={})
        >>> restored = TensorDictReplayBuffer(storage=LazyTensorStorage(1000))
        >>> FilledReplayBufferAdapter().load(restored, folder, map_location=None, tensor_load_kwargs={}, args=(),
        ...                                  kwargs={})
        >>> len(restored), restored.storage.get(slice(0, 4))["x"].tolist()
        (4, [0.0, 1.0, 2.0, 3.0])
    """

    adapter_id = "torchrl_ltl.filled_replay_buffer"
    data_file = "rows.npz"
    held_file = "held.npz"
    state_file = "cursor.pt"

    def save(self, component: ReplayBuffer, path: Path, *, args, kwargs) -> None:
        path.mkdir(parents=True, exist_ok=True)
        storage = component.storage
        filled = storage.shape[0] if len(storage) else 0  # along the storage's first dim (time, for ndim=2)
        rows = storage.get(slice(0, filled)) if filled else None
        arrays, nested = _arrays(rows) if filled else ({}, {})
        np.savez_compressed(path / self.data_file, **arrays)
        # The steps an n-step transform holds back until the next ones arrive are part of the buffer's state:
        # without them a resumed run would store different rows than the uninterrupted one.
        held = [None if t._buffer is None else (t._buffer, *_arrays(t._buffer)) for t in _multi_steps(component)]
        held_arrays = {f"{i}/{key}": value for i, h in enumerate(held) if h is not None for key, value in h[1].items()}
        np.savez_compressed(path / self.held_file, **held_arrays)
        # The rows' whole batch shape: items may have batch dims of their own (a recurrent network's [L] sequences).
        state = {"writer": component.writer.state_dict(), "filled": filled, "nested": nested,
                 "shape": list(rows.batch_size) if filled else [],
                 "held": [None if h is None else (list(h[0].batch_size), h[2]) for h in held]}  # fmt: skip
        torch.save(state, path / self.state_file)

    def load(self, component: ReplayBuffer, path: Path, *, map_location, tensor_load_kwargs, args, kwargs) -> None:
        state = torch.load(path / self.state_file, weights_only=True)
        arrays = _read_npz(path / self.data_file)
        if state["filled"]:
            # Checkpoints without "shape": the "next" entries share the rows' batch shape.
            shape = state.get("shape") or state["nested"].get("next")
            shape = shape or next(iter(arrays.values())).shape[: component.storage.ndim]
            data = _tensordict(arrays, state["nested"], shape)
            component.storage.set(slice(0, state["filled"]), data.to(component.storage.device))
        component.writer.load_state_dict(state["writer"])
        held = _read_npz(path / self.held_file) if (path / self.held_file).exists() else {}
        for i, (transform, saved) in enumerate(zip(_multi_steps(component), state.get("held", []), strict=False)):
            if saved is not None:
                batch_size, nested = saved
                mine = {key[len(f"{i}/") :]: value for key, value in held.items() if key.startswith(f"{i}/")}
                transform._buffer = _tensordict(mine, nested, torch.Size(batch_size)).to(component.storage.device)


def _multi_steps(component: ReplayBuffer) -> list[MultiStepTransform]:
    transform = component.transform
    return [
        t for t in (transform if isinstance(transform, Compose) else [transform]) if isinstance(t, MultiStepTransform)
    ]


def _arrays(data: TensorDictBase) -> tuple[dict[str, np.ndarray], dict[str, list[int]]]:
    """A tensordict's leaves as NumPy arrays by ``/``-joined key, and the batch sizes of its nested tensordicts
    (they may have more batch dims than the storage: the agents' ``[N, agents]`` entries)."""
    arrays = {_path(key): value.cpu().numpy() for key, value in data.items(True, True)}
    nested = {_path(key): list(value.batch_size) for key, value in data.items(True) if is_tensor_collection(value)}
    return arrays, nested


def _tensordict(arrays: Mapping[str, torch.Tensor], nested: Mapping[str, list[int]], shape: torch.Size) -> TensorDict:
    data = TensorDict({tuple(key.split("/")): value for key, value in arrays.items()}, batch_size=shape)
    for key in sorted(nested, key=lambda k: k.count("/")):  # parents first
        nested_key, batch_size = tuple(key.split("/")), torch.Size(nested[key])
        if data.get(nested_key, None) is None:  # a nested tensordict without leaves
            data.set(nested_key, TensorDict({}, batch_size=batch_size))
        data.get(nested_key).batch_size = batch_size
    return data


def _read_npz(path: Path) -> dict[str, torch.Tensor]:
    with np.load(path) as npz:
        bad = npz.zip.testzip()  # CRC of every member: a damaged file fails here, not as zeros later
        if bad is not None:
            raise CheckpointError(f"{path}: member {bad} is damaged")
        return {key: torch.from_numpy(npz[key]) for key in npz.files}


def _path(key: str | tuple[str, ...]) -> str:
    return key if isinstance(key, str) else "/".join(key)


class RunCheckpoint:
    """The checkpoints of one training run (``<run_dir>/checkpoint``), on ``torchrl.checkpoint``.

    Args:
        run_dir: the run folder.
        components: what to save: JSON-able values (config, counters, histories: restored in place when
            they are dicts or lists) and objects with ``state_dict`` / ``load_state_dict`` (learners, RNG).
        replay_buffer: saved with :class:`FilledReplayBufferAdapter` when given.
        keep_last: checkpoints kept.
        resume_from: the checkpoint :meth:`restore` loads (see :meth:`newest_usable`).

    Examples:
        >>> import tempfile, torch
        >>> run_dir = tempfile.mkdtemp()
        >>> progress, net = {"frames": 0}, torch.nn.Linear(2, 1)
        >>> run = RunCheckpoint(run_dir, components={"progress": progress, "net": net})
        >>> progress["frames"] = 512
        >>> path = run.save(step=512)
        >>> progress["frames"] = 0
        >>> newest = RunCheckpoint.newest_usable(run_dir)
        >>> RunCheckpoint(run_dir, components={"progress": progress, "net": net}, resume_from=newest).restore()
        >>> newest.name, progress["frames"]
        ('checkpoint-000000000512', 512)
    """

    def __init__(
        self,
        run_dir: str | os.PathLike,
        *,
        components: Mapping[str, Any],
        replay_buffer: ReplayBuffer | None = None,
        keep_last: int = 2,
        resume_from: Path | None = None,
    ) -> None:
        self.directory = Path(run_dir) / CHECKPOINT_DIR
        self.checkpoint = Checkpoint()
        for name, value in components.items():
            adapter = _TORCH_FILES if hasattr(value, "state_dict") else JSONCheckpointAdapter()
            self.checkpoint.register(name, value, adapter=adapter)
        self.checkpoint.register("rng", GlobalRNGState(), adapter=_TORCH_FILES)
        if replay_buffer is not None:
            self.checkpoint.register("replay_buffer", replay_buffer, adapter=FilledReplayBufferAdapter())
        self.runner = RunCheckpointer(
            self.checkpoint, directory=self.directory, interval=1, keep_last=keep_last, resume_path=resume_from
        )

    def save(self, step: int) -> Path | None:
        """Write the checkpoint of ``step`` (frames) unless one was written at that step, then its checksums;
        prune old ones."""
        path = self.runner.save(step, force=True)
        if path is not None:
            _write_checksums(path)
        return path

    def restore(self) -> None:
        """Load every component from ``resume_from`` (the RNG state last, so building the run draws nothing)."""
        self.runner.restore()

    @staticmethod
    def exists(run_dir: str | os.PathLike) -> bool:
        """Whether the run folder holds any checkpoint, usable or not."""
        directory = Path(run_dir) / CHECKPOINT_DIR
        return directory.is_dir() and any(p.name.startswith("checkpoint-") for p in directory.iterdir())

    @staticmethod
    def newest_usable(run_dir: str | os.PathLike, *, replay_buffer: bool = True) -> Path:
        """The newest checkpoint of the run whose every component reads back whole.

        A damaged newer checkpoint is named in a warning and skipped.

        Raises:
            ConfigError: no checkpoint, or none usable (naming each damaged file and how to start fresh).
        """
        directory = Path(run_dir) / CHECKPOINT_DIR
        if not RunCheckpoint.exists(run_dir):
            raise ConfigError(f"resume=true but there is no checkpoint in {str(directory)!r} to continue from.")
        # The rotation lists absolute paths: a relative run folder must be compared resolved.
        recognised = {p.resolve() for p in CheckpointRotation(directory, keep_last=1).checkpoints()}
        candidates = sorted((p for p in directory.iterdir() if p.name.startswith("checkpoint-")), reverse=True)
        problems = []
        for path in candidates:
            problem = "its manifest is damaged" if path.resolve() not in recognised else _damage(path, replay_buffer)
            if problem is None and not (path / CHECKSUMS).is_file():
                warnings.warn(
                    f"checkpoint {path} has no {CHECKSUMS} (its save was interrupted after the files were written); "
                    "every file reads back whole, so it is used.",
                    stacklevel=2,
                )
            if problem is None:
                if problems:
                    warnings.warn(
                        f"{'; '.join(problems)}; resuming from the previous checkpoint {path} instead.", stacklevel=2
                    )
                return path
            problems.append(f"checkpoint {path} is damaged ({problem})")
        raise ConfigError(
            f"{'; '.join(problems)}. No usable checkpoint is left: delete {str(directory)!r} to start the run afresh "
            "(or run with resume=false and another run_dir)."
        )

    @staticmethod
    def read_manifest(path: Path) -> dict[str, Any]:
        """The manifest of the checkpoint at ``path`` (its components, metadata, versions)."""
        return Checkpoint.manifest(path)

    @staticmethod
    def read(path: Path, component: str) -> Any:
        """One stored JSON or state-dict component of the checkpoint at ``path`` (no live object needed)."""
        return Checkpoint.read_component(path, component)


def save_best_policy(run_dir: str | os.PathLike, policy: torch.nn.Module, evaluation: Mapping[str, Any]) -> Path:
    """Write ``policy``'s weights and the evaluation that made it the best to ``<run_dir>/best_policy``."""
    best = Checkpoint()
    best.register("policy", policy, adapter=_TORCH_FILES)
    best.register("evaluation", dict(evaluation), adapter=JSONCheckpointAdapter())
    return best.save(Path(run_dir) / BEST_POLICY)


def load_best_policy(run_dir: str | os.PathLike, policy: torch.nn.Module) -> dict[str, Any]:
    """Load the best evaluated weights of a run into ``policy``; returns the evaluation that chose them.

    Raises:
        ConfigError: the run has no best policy (it never evaluated), or it is damaged.
    """
    path = Path(run_dir) / BEST_POLICY
    if not Checkpoint.is_checkpoint(path):
        raise ConfigError(f"{str(path)!r} holds no best policy: the run has not finished an evaluation yet.")
    evaluation: dict[str, Any] = {}
    best = Checkpoint()
    best.register("policy", policy, adapter=_TORCH_FILES)
    best.register("evaluation", evaluation, adapter=JSONCheckpointAdapter())
    try:
        best.load(path)
    except _LOAD_ERRORS as error:
        raise ConfigError(f"the best policy in {str(path)!r} is damaged ({error}).") from None
    return evaluation


def _damage(path: Path, replay_buffer: bool) -> str | None:
    """What is wrong with a checkpoint's files, or ``None`` if every one is as it was written.

    With the checkpoint's checksums (sizes and SHA-256 of every file) the files are compared with them;
    without (a save interrupted after the files were written) each component is read back.
    """
    manifest = Checkpoint.manifest(path)
    skipped = {
        record["path"]
        for record in manifest["components"].values()
        if record["adapter"] == FilledReplayBufferAdapter.adapter_id and not replay_buffer
    }  # a resume that leaves the replay buffer out does not read it
    if (path / CHECKSUMS).is_file():
        return _checksum_damage(path, skipped)
    for name, record in manifest["components"].items():
        if record["path"] in skipped:
            continue
        files = [path / record["path"] / f for f in record["files"]]
        missing = [f for f in files if not f.is_file()]
        if missing:
            return f"{missing[0]} is missing"
        if record["adapter"] == FilledReplayBufferAdapter.adapter_id:
            checks = [(f, partial(_check_replay_file, f)) for f in files]
        else:
            checks = [
                (files[0] if len(files) == 1 else path / record["path"], partial(Checkpoint.read_component, path, name))
            ]
        for file, check in checks:
            try:
                check()
            except _LOAD_ERRORS as error:
                return f"{file} does not read back: {type(error).__name__}: {str(error).splitlines()[0]}"
    return None


def _write_checksums(path: Path) -> None:
    """Sizes and SHA-256 of every file of the checkpoint, written atomically beside them."""
    files = sorted(f for f in path.rglob("*") if f.is_file() and f.name != CHECKSUMS)
    sums = {f.relative_to(path).as_posix(): {"bytes": f.stat().st_size, "sha256": _sha256(f)} for f in files}
    staged = path / f".{CHECKSUMS}.tmp"
    staged.write_text(json.dumps(sums, indent=1))
    os.replace(staged, path / CHECKSUMS)


def _checksum_damage(path: Path, skipped: set[str]) -> str | None:
    try:
        sums = json.loads((path / CHECKSUMS).read_text())
    except (OSError, ValueError) as error:
        return f"{path / CHECKSUMS} does not read back: {type(error).__name__}"
    for name, expected in sums.items():
        if name.rsplit("/", 1)[0] in skipped:
            continue
        file = path / name
        if not file.is_file():
            return f"{file} is missing"
        size = file.stat().st_size
        if size != expected["bytes"]:
            return f"{file} has {size:,} bytes where {expected['bytes']:,} were written"
        if _sha256(file) != expected["sha256"]:
            return f"{file} differs from what was written (SHA-256)"
    return None


def _sha256(file: Path) -> str:
    digest = hashlib.sha256()
    with file.open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _check_replay_file(file: Path) -> None:
    if file.suffix == ".npz":
        with zipfile.ZipFile(file) as archive:
            bad = archive.testzip()
        if bad is not None:
            raise CheckpointError(f"member {bad} is damaged")
    else:
        torch.load(file, weights_only=True)
