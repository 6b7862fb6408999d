"""Checkpoints: only the filled replay rows (any storage layout, nested batch dims), rotation, damage detection with
the file named, the best policy."""

from __future__ import annotations

import json

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.training import FilledReplayBufferAdapter, RunCheckpoint, load_best_policy, save_best_policy


def _batch(step: int, envs: int = 4, time: int = 5) -> TensorDict:
    x = torch.arange(envs * time, dtype=torch.float32).reshape(envs, time) + 1000 * step
    agents = TensorDict({"q": torch.full((envs, time, 2, 3), step)}, [envs, time, 2])
    return TensorDict({"x": x, "next": {"done": torch.zeros(envs, time, 1, dtype=torch.bool)}, "agents": agents},
                      [envs, time])  # fmt: skip


def _round_trip(buffer: TensorDictReplayBuffer, tmp_path, capacity: int, ndim: int) -> TensorDictReplayBuffer:
    adapter = FilledReplayBufferAdapter()
    adapter.save(buffer, tmp_path, args=(), kwargs={})
    restored = TensorDictReplayBuffer(storage=LazyTensorStorage(capacity, ndim=ndim), batch_size=4)
    adapter.load(restored, tmp_path, map_location=None, tensor_load_kwargs={}, args=(), kwargs={})
    return restored


@pytest.mark.parametrize(("ndim", "batches"), [(1, 2), (1, 7), (2, 2), (2, 7)])  # partly filled, then wrapped round
def test_filled_rows_round_trip_and_continue_alike(tmp_path, ndim, batches):
    capacity = 100
    original = TensorDictReplayBuffer(storage=LazyTensorStorage(capacity, ndim=ndim), batch_size=4)
    for step in range(batches):
        original.extend(_batch(step) if ndim == 2 else _batch(step).reshape(-1))
    restored = _round_trip(original, tmp_path, capacity, ndim)
    assert len(restored) == len(original) and restored.writer.state_dict() == original.writer.state_dict()
    filled = original.storage.shape[0]
    before, after = original.storage.get(slice(0, filled)), restored.storage.get(slice(0, filled))
    assert after.batch_size == before.batch_size and after["agents"].batch_size == before["agents"].batch_size
    assert (after == before).all()
    # Both go on alike: the next batch lands on the same rows, and the capacity is the configured one.
    for buffer in (original, restored):
        buffer.extend(_batch(99) if ndim == 2 else _batch(99).reshape(-1))
    assert len(restored) == len(original) and (restored.storage.get(slice(0, filled)) == original.storage.get(
        slice(0, filled))).all()  # fmt: skip


@pytest.mark.parametrize("saved_shape", [True, False], ids=["shape", "older_checkpoint"])
def test_sequence_items_come_back_as_sequences(tmp_path, saved_shape):
    # A recurrent network's buffer: ndim=1 storage of [time]-long items (rows of [env, time] batches).
    original = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=2)
    original.extend(_batch(0))
    FilledReplayBufferAdapter().save(original, tmp_path, args=(), kwargs={})
    if not saved_shape:  # written before the rows' shape was saved: it is read off the "next" entries
        cursor = tmp_path / FilledReplayBufferAdapter.state_file
        torch.save({k: v for k, v in torch.load(cursor, weights_only=True).items() if k != "shape"}, cursor)
    restored = TensorDictReplayBuffer(storage=LazyTensorStorage(100), batch_size=2)
    FilledReplayBufferAdapter().load(restored, tmp_path, map_location=None, tensor_load_kwargs={}, args=(), kwargs={})
    assert restored.storage.get(slice(0, 4)).batch_size == (4, 5) and restored.sample().batch_size == (2, 5)
    assert (restored.storage.get(slice(0, 4)) == original.storage.get(slice(0, 4))).all()


def test_only_the_filled_rows_are_written(tmp_path):
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(1_000_000))
    buffer.extend(_batch(0).reshape(-1))
    FilledReplayBufferAdapter().save(buffer, tmp_path, args=(), kwargs={})
    assert sum(f.stat().st_size for f in tmp_path.iterdir()) < 20_000  # 20 rows, not a million


def test_damaged_checkpoints_are_named_and_skipped(tmp_path):
    net, progress = torch.nn.Linear(3, 2), {"frames": 0}
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
    buffer.extend(_batch(0).reshape(-1))
    run = RunCheckpoint(tmp_path, components={"progress": progress, "net": net}, replay_buffer=buffer)
    for frames in (100, 200, 300):
        progress["frames"] = frames
        run.save(frames)
    newest, middle = sorted((tmp_path / "checkpoint").iterdir(), reverse=True)  # keep_last=2
    assert RunCheckpoint.newest_usable(tmp_path) == newest

    (state,) = (newest / "components").glob("*-net/state.pt")
    state.write_bytes(state.read_bytes()[:50])
    with pytest.warns(UserWarning, match=rf"checkpoint {newest} is damaged \({state} has [\d,]+ bytes where"):
        assert RunCheckpoint.newest_usable(tmp_path) == middle
    (rows,) = (middle / "components").glob("*-replay_buffer/rows.npz")
    rows.unlink()
    with pytest.raises(ConfigError, match=rf"{rows} is missing.*No usable checkpoint is left: delete"):
        RunCheckpoint.newest_usable(tmp_path)
    # Without the replay buffer (checkpoint.replay_buffer=false on resume) the middle one is usable again.
    with pytest.warns(UserWarning, match="resuming from the previous checkpoint"):
        usable = RunCheckpoint.newest_usable(tmp_path, replay_buffer=False)
    assert usable == middle
    progress["frames"] = -1
    RunCheckpoint(tmp_path, components={"progress": progress, "net": net}, resume_from=usable).restore()
    assert progress["frames"] == 200

    with pytest.raises(ConfigError, match="resume=true but there is no checkpoint"):
        RunCheckpoint.newest_usable(tmp_path / "elsewhere")


def test_a_relative_run_folder_resumes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    progress = {"frames": 100}
    RunCheckpoint("runs/seed0", components={"progress": progress}).save(100)
    newest = RunCheckpoint.newest_usable("runs/seed0")
    assert newest.resolve() == next((tmp_path / "runs/seed0/checkpoint").iterdir()).resolve()
    assert RunCheckpoint.read(newest, "progress")["frames"] == 100


def test_best_policy(tmp_path):
    policy = torch.nn.Linear(3, 2)
    save_best_policy(tmp_path, policy, {"frames": 512, "ratio_to_oracle": 0.9})
    restored = torch.nn.Linear(3, 2)
    assert load_best_policy(tmp_path, restored) == {"frames": 512, "ratio_to_oracle": 0.9}
    assert torch.equal(restored.weight, policy.weight)
    with pytest.raises(ConfigError, match="holds no best policy"):
        load_best_policy(tmp_path / "none", restored)


def test_checksums_guard_every_file(tmp_path):
    net = torch.nn.Linear(3, 2)
    run = RunCheckpoint(tmp_path, components={"net": net, "progress": {"frames": 1}})
    path = run.save(1)
    sums = json.loads((path / "checksums.json").read_text())
    assert {name.split("/")[-1] for name in sums} >= {"manifest.json", "state.pt", "value.json"}
    # A zeroed file keeps its size: the checksum catches it, the data is never loaded.
    (state,) = path.glob("components/*-net/state.pt")
    state.write_bytes(bytes(state.stat().st_size))
    with pytest.raises(ConfigError, match=rf"{state} differs from what was written \(SHA-256\)"):
        RunCheckpoint.newest_usable(tmp_path)
    # A save interrupted after its files but before its checksums: used if every file reads back, with a warning.
    path = run.save(2)
    (path / "checksums.json").unlink()
    with pytest.warns(UserWarning, match="has no checksums.json .* every file reads back whole"):
        assert RunCheckpoint.newest_usable(tmp_path) == path
