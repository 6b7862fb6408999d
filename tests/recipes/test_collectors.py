"""The recipes with their envs stepped in worker processes and Ray actors: the same outputs as the sync run,
batches of the same size, and a resume that continues the checkpoint's weights, buffer and counters."""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time

import pytest
from hydra import compose, initialize_config_dir

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.training import RunCheckpoint

from .conftest import CONFIG_DIR, RECIPES, SMOKE

# Two workers of 4 envs each (env.num_envs=8 of the smoke settings); figures on, to compare every output.
WORKERS = ["collector.workers=2", "outputs.figures=true", "checkpoint.interval_frames=128"]
RAY = pytest.param(
    "ray", marks=pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason='needs pip install -e ".[ray]"')
)


def _outputs(run_dir) -> set[str]:
    """The run folder's outputs, by kind: metrics, model, figures, checkpoints, best policy (not the logs)."""
    return {p.relative_to(run_dir).parts[0] for p in run_dir.iterdir()} - {"logs", ".hydra"}


@pytest.fixture(scope="module")
def sync_outputs(recipe, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("sync") / "run"
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name="goal_mlp", overrides=[*SMOKE, *WORKERS[1:], "loss.n_steps=1", f"run_dir={run_dir}"])
    metrics = recipe.train(cfg)
    return _outputs(run_dir), metrics


@pytest.mark.parametrize("kind", ["multi_sync", "multi_async", RAY])
def test_workers_write_the_sync_runs_outputs(recipe, make_cfg, tmp_path, sync_outputs, kind):
    outputs, sync = sync_outputs
    assert {"metrics.json", "model.pt", "checkpoint", "best_policy", "reward_curve.png", "path.png"} <= outputs
    metrics = recipe.train(make_cfg("goal_mlp", f"collector.kind={kind}", *WORKERS, "loss.n_steps=1"))
    assert _outputs(tmp_path / "run") == outputs
    # Batches of 128 frames whoever collects them: the same frames, updates and evaluation points.
    for key in ("frames", "updates"):
        assert metrics[key] == sync[key] == {"frames": 256, "updates": 4}[key]
    assert [e["frames"] for e in metrics["evaluations"]] == [128, 256]
    assert metrics["config"]["collector"]["kind"] == kind and metrics["final"]["episodes"] == 4
    assert RunCheckpoint.read(RunCheckpoint.newest_usable(tmp_path / "run"), "progress")["frames"] == 256


def test_multi_sync_resumes_weights_buffer_and_counters_not_episodes(recipe, make_cfg, tmp_path):
    # n-step returns (the quickstart's 5) go through multi_sync's [env, time] batches as through sync's.
    common = ["collector.kind=multi_sync", "collector.workers=2", "checkpoint.interval_frames=128"]
    first = recipe.train(make_cfg("quickstart", *common))
    resumed = recipe.train(make_cfg("quickstart", *common, "resume=true", "collector.total_frames=384"))
    assert resumed["frames"] == 384 and resumed["resumes"] == [{"frames": 256, "exact": False, "changes": {
        "collector.total_frames": [256, 384]}}]  # fmt: skip
    assert resumed["updates"] == first["updates"] + 2  # the optimiser's counters went on
    assert resumed["episode_returns"][: len(first["episode_returns"])] == first["episode_returns"]
    learner = RunCheckpoint.read(RunCheckpoint.newest_usable(tmp_path / "run"), "learners")["learners"][0]
    assert {int(s["step"]) for s in learner["optimizer"]["state"].values()} == {resumed["updates"]}

    # Another collector is a learning setting: taken with resume_changes=true only, and recorded.
    back = ["collector.kind=sync", "collector.workers=1", "checkpoint.interval_frames=128", "resume=true",
            "collector.total_frames=512"]  # fmt: skip
    with pytest.raises(ConfigError, match=r"changed learning settings \(collector\.kind: 'multi_sync' -> 'sync'"):
        recipe.train(make_cfg("quickstart", *back))
    synced = recipe.train(make_cfg("quickstart", *back, "resume_changes=true"))
    assert synced["frames"] == 512 and synced["updates"] == resumed["updates"] + 2
    assert synced["resumes"][-1]["exact"] is False  # the multi_sync checkpoint holds no in-flight episodes


@pytest.mark.slow
def test_ctrl_c_stops_the_workers_after_a_checkpoint(tmp_path):
    # Ctrl-C in a terminal signals the whole process group, the workers too: they leave it to the trainer,
    # which finishes the batch, saves and stops them.
    run_dir = tmp_path / "run"
    mine = {"collector.kind": "multi_sync", "collector.workers": 2, "collector.total_frames": 2_000_000,
            "loss.n_steps": 1, "logger.backend": "csv", "logger.interval_frames": 1024, "eval.interval_frames": 10**6,
            "run_dir": run_dir}  # fmt: skip
    base = [o for o in SMOKE if o.split("=")[0] not in mine] + [f"{key}={value}" for key, value in mine.items()]
    command = [sys.executable, str(RECIPES / "dqn.py"), "--config-name", "goal_mlp", *base]
    process = subprocess.Popen(command, env=dict(os.environ, WANDB_SILENT="true"), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, start_new_session=True)  # fmt: skip
    epsilon = run_dir / "logs" / "goal_mlp-seed0" / "scalars" / "train" / "epsilon.csv"
    deadline = time.monotonic() + 180
    while not epsilon.is_file():
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()[0]
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGINT)
    out, _ = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGINT, out
    stopped = RunCheckpoint.read(RunCheckpoint.newest_usable(run_dir), "progress")["frames"]
    assert 0 < stopped < 2_000_000 and f"SIGINT: stopped at {stopped:,} frames with a checkpoint" in out
