"""Checkpoints on torchrl.checkpoint: a resumed run continues the counters, replay buffer, optimiser, networks and
logs of the first; SIGTERM saves before exit; damaged checkpoints are named and fall back; changed settings are
applied or refused, never half-applied."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.training import RunCheckpoint

from .conftest import RECIPES, SMOKE


def _newest(run_dir):
    return RunCheckpoint.newest_usable(run_dir)


def _stored_rows(checkpoint) -> int:
    (folder,) = (checkpoint / "components").glob("*-replay_buffer")
    with np.load(folder / "rows.npz") as rows:
        return len(rows[rows.files[0]])


def _adam_steps(checkpoint) -> set[int]:
    learner = RunCheckpoint.read(checkpoint, "learners")["learners"][0]
    return {int(s["step"]) for s in learner["optimizer"]["state"].values()}


def test_resume_continues_from_checkpoint(recipe, make_cfg, tmp_path):
    run_dir = tmp_path / "run"
    one_step = "loss.n_steps=1"  # every frame a row at once (n-step storage holds the last steps back)
    first = recipe.train(make_cfg("task2_static_q", "checkpoint.interval_frames=128", one_step))
    checkpoint = _newest(run_dir)
    assert RunCheckpoint.read(checkpoint, "progress")["frames"] == 256 and _stored_rows(checkpoint) == 256
    assert _adam_steps(checkpoint) == {first["updates"]} == {4}

    # The same command with resume=true and a longer run goes on where it stopped.
    resumed = recipe.train(make_cfg("task2_static_q", "checkpoint.interval_frames=128", "resume=true",
                                    "collector.total_frames=512", one_step))  # fmt: skip
    checkpoint = _newest(run_dir)
    assert resumed["frames"] == RunCheckpoint.read(checkpoint, "progress")["frames"] == 512
    assert _stored_rows(checkpoint) == 512  # 256 old + 256 new frames
    assert _adam_steps(checkpoint) == {resumed["updates"]} == {8}  # the optimiser went on from 4 steps
    assert [e["frames"] for e in resumed["evaluations"]] == [128, 256, 384, 512]
    assert resumed["episode_returns"][: len(first["episode_returns"])] == first["episode_returns"]
    assert resumed["train_seconds"] > first["train_seconds"]
    # keep_last=2: the two newest checkpoints stay, the older ones are pruned.
    assert _names(run_dir) == ["checkpoint-000000000384", "checkpoint-000000000512"]


def _names(run_dir) -> list[str]:
    return sorted(p.name for p in (run_dir / "checkpoint").iterdir())


def test_resume_restores_networks_and_keeps_the_best_policy(recipe, make_cfg, tmp_path):
    run_dir = tmp_path / "run"
    first = recipe.train(make_cfg("task2_static_label"))
    # Nothing left to collect: the resumed run only restores, evaluates and saves the model.
    again = recipe.train(make_cfg("task2_static_label", "resume=true", "eval.final_policy=last"))
    assert again["frames"] == 256 and again["updates"] == first["updates"] == 2 and again["best"] == first["best"]
    actor = torch.load(run_dir / "model.pt", weights_only=False)["actor"]
    loss = RunCheckpoint.read(_newest(run_dir), "learners")["learners"][0]["loss"]
    assert len(actor) > 10
    for key, value in actor.items():  # model.pt is the checkpoint's trained online network (final_policy=last)
        assert torch.equal(value, loss[f"value_network_params.{key}"]), key
    best = first["best"]
    assert best["ratio_to_oracle"] == max(e["ratio_to_oracle"] for e in first["evaluations"])
    assert (run_dir / "best_policy" / "manifest.json").is_file()


def test_resume_restores_the_belief_and_its_state_values(recipe, make_cfg, tmp_path):
    """network.kind=belief_qmdp: the checkpoint holds the belief network beside DQN's Q*, and a resume brings both
    back into the actor that is saved."""
    run_dir, belief_qmdp = tmp_path / "run", ("office_task1_1dir", "network.kind=belief_qmdp")
    recipe.train(make_cfg(*belief_qmdp))
    recipe.train(make_cfg(*belief_qmdp, "resume=true", "eval.final_policy=last"))
    actor = torch.load(run_dir / "model.pt", weights_only=False)["actor"]
    learner = RunCheckpoint.read(_newest(run_dir), "learners")["learners"][0]
    belief = {key.split("module.belief.", 1)[1]: value for key, value in actor.items() if "module.belief." in key}
    assert belief.keys() == learner["belief"].keys() and len(belief) > 5
    for key, value in belief.items():
        assert torch.equal(value, learner["belief"][key]), key
    state_q = {key.split("module.state_q.", 1)[1]: value for key, value in actor.items() if "module.state_q." in key}
    online = {key.split("value_network_params.module.0.module.", 1)[1]: value for key, value in learner["loss"].items()
              if key.startswith("value_network_params.module.0.module.")}  # fmt: skip
    assert state_q.keys() == online.keys() and len(state_q) > 2
    for key, value in state_q.items():
        assert torch.equal(value, online[key]), key


def test_resume_guards(recipe, make_cfg):
    with pytest.raises(ConfigError, match="resume=true but there is no checkpoint"):
        recipe.train(make_cfg("goal_lstm", "resume=true"))
    recipe.train(make_cfg("goal_lstm"))
    with pytest.raises(ConfigError, match="resume=false but .* holds a checkpoint; pass resume=true"):
        recipe.train(make_cfg("goal_lstm"))


def test_changed_settings_on_resume_are_applied_or_refused(recipe, make_cfg, tmp_path, capsys):
    recipe.train(make_cfg("task2_static_q"))
    changed = ["resume=true", "env.num_envs=16", "network.dual_lstm.observation_hidden=7", "resume_changes=true"]
    with pytest.raises(ConfigError, match=r"env\.num_envs: 8 -> 16.*network\.dual_lstm\.observation_hidden: 20 -> 7"):
        recipe.train(make_cfg("task2_static_q", *changed))  # the saved state has another shape: never
    with pytest.raises(
        ConfigError, match=r"changed learning settings \(optim\.lr: 0\.001 -> 0\.5\).*resume_changes=true"
    ):
        recipe.train(make_cfg("task2_static_q", "resume=true", "optim.lr=0.5"))
    # With the flag the new learning rate is applied to the restored optimiser, and recorded.
    metrics = recipe.train(make_cfg("task2_static_q", "resume=true", "resume_changes=true", "optim.lr=0.5",
                                    "collector.total_frames=384"))  # fmt: skip
    assert "optim.lr: 0.001 -> 0.5" in capsys.readouterr().out
    learner = RunCheckpoint.read(_newest(tmp_path / "run"), "learners")["learners"][0]
    assert [g["lr"] for g in learner["optimizer"]["param_groups"]] == [0.5] and metrics["config"]["optim"]["lr"] == 0.5
    assert metrics["resumes"] == [{"frames": 256, "exact": True, "changes": {"collector.total_frames": [256, 384],
                                                                             "optim.lr": [0.001, 0.5]}}]  # fmt: skip


def test_damaged_checkpoint_falls_back_or_names_the_file(recipe, make_cfg, tmp_path):
    run_dir = tmp_path / "run"
    recipe.train(make_cfg("task2_static_q", "checkpoint.interval_frames=128"))
    newest, previous = sorted((run_dir / "checkpoint").iterdir(), reverse=True)
    (learners,) = (newest / "components").glob("*-learners/state.pt")
    learners.write_bytes(learners.read_bytes()[:100])  # truncated, as by a full disk
    with pytest.warns(
        UserWarning,
        match=rf"{learners} has [\d,]+ bytes where [\d,]+ were written.*resuming from the previous checkpoint",
    ):
        resumed = recipe.train(make_cfg("task2_static_q", "checkpoint.interval_frames=128", "resume=true",
                                        "collector.total_frames=384"))  # fmt: skip
    assert previous.name == "checkpoint-000000000128"
    assert [e["frames"] for e in resumed["evaluations"]] == [128, 256, 384] and resumed["frames"] == 384
    assert _names(run_dir) == ["checkpoint-000000000256", "checkpoint-000000000384"]  # 256 written anew, whole

    for checkpoint in (run_dir / "checkpoint").iterdir():  # now every checkpoint is damaged
        for rows in (checkpoint / "components").glob("*-replay_buffer/rows.npz"):
            rows.write_bytes(rows.read_bytes()[: len(rows.read_bytes()) // 2])
    with pytest.raises(
        ConfigError, match=r"rows\.npz has [\d,]+ bytes where [\d,]+ were written.*No usable checkpoint is left: delete"
    ):
        recipe.train(make_cfg("task2_static_q", "resume=true", "collector.total_frames=512"))


def test_a_short_run_folder_is_small(recipe, make_cfg, tmp_path):
    # 20,480 frames into a 500,000-frame buffer: only the filled rows are saved, compressed.
    recipe.train(make_cfg("task2_static_q", "collector.total_frames=20480", "collector.frames_per_batch=2048",
                          "buffer.size=500000", "eval.interval_frames=20480"))  # fmt: skip
    size = sum(f.stat().st_size for f in (tmp_path / "run").rglob("*") if f.is_file())
    assert size < 5_000_000, size


@pytest.mark.slow
def test_sigterm_saves_and_resume_continues_the_log(tmp_path):
    """Kill a real run with SIGTERM mid-training, resume it: the CSV scalars continue without a gap or a duplicate."""
    run_dir = tmp_path / "run"
    mine = {"logger.backend": "csv", "logger.interval_frames": 1024, "checkpoint.interval_frames": "null",
            "eval.interval_frames": 50_000, "run_dir": run_dir}  # fmt: skip
    base = [o for o in SMOKE if o.split("=")[0] not in (*mine, "collector.total_frames")]
    base += [f"{key}={value}" for key, value in mine.items()]
    command = [sys.executable, str(RECIPES / "dqn.py"), "--config-name", "task2_static_q", *base]
    env = dict(os.environ, WANDB_SILENT="true")
    process = subprocess.Popen(
        [*command, "collector.total_frames=200000"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    epsilon = run_dir / "logs" / "task2_static_q-seed0" / "scalars" / "train" / "epsilon.csv"
    deadline = time.monotonic() + 120
    while not (epsilon.is_file() and len(epsilon.read_text().splitlines()) >= 3):
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()[0]
        time.sleep(0.2)
    process.send_signal(signal.SIGTERM)
    out, _ = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGTERM, out
    assert "SIGTERM: stopped at" in out and "continue with resume=true" in out
    stopped = RunCheckpoint.read(_newest(run_dir), "progress")["frames"]
    assert 0 < stopped < 200_000

    resumed = [*command, "resume=true", f"collector.total_frames={stopped + 4096}"]
    done = subprocess.run(resumed, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    steps = [int(line.split(",")[0]) for line in epsilon.read_text().splitlines()]
    assert steps == list(range(1024, steps[-1] + 1, 1024)) and steps[-1] >= stopped + 4096 - 1024


def _learning_record(metrics: dict) -> dict:
    """What a run learned and reported, without its wall-clock times."""
    timeless = [{k: v for k, v in e.items() if k != "seconds"} for e in metrics["evaluations"]]
    final = {k: v for k, v in metrics["final"].items() if k != "seconds"}
    return {"evaluations": timeless, "episode_returns": metrics["episode_returns"], "final": final,
            "updates": metrics["updates"], "episodes": metrics["episodes"]}  # fmt: skip


def _scalars(run_dir, name: str) -> dict[str, list[str]]:
    folder = run_dir / "logs" / f"{name}-seed0" / "scalars"
    return {str(f.relative_to(folder)): f.read_text().splitlines() for f in sorted(folder.rglob("*.csv"))
            if not f.name.startswith("seconds")}  # fmt: skip


RECURRENT = ("office_task1_1dir", "network.kind=recurrent", "network.recurrent.memory_hidden=16", "loss.burn_in=4")


@pytest.mark.parametrize("experiment", [("task2_static_q",), RECURRENT], ids=["dual_lstm", "recurrent"])
def test_a_resumed_run_is_the_uninterrupted_run(recipe, make_cfg, tmp_path, experiment):
    # In-flight episodes, windows, histories, memories, the env's generator and the scalar window continue
    # exactly; the recurrent network's replayed sequences come back as sequences.
    name, *settings = experiment
    common = ["logger.backend=csv", "checkpoint.interval_frames=128", "collector.total_frames=768",
              "eval.interval_frames=256", "logger.interval_frames=128", "eval.final_episodes=8", *settings]  # fmt: skip
    whole = recipe.train(make_cfg(name, *common, f"run_dir={tmp_path / 'whole'}"))
    # Stopped at an evaluation frame, so that the first part's closing evaluation is one the whole run has too.
    recipe.train(make_cfg(name, *common, "collector.total_frames=512", f"run_dir={tmp_path / 'parts'}"))
    parts = recipe.train(make_cfg(name, *common, "resume=true", f"run_dir={tmp_path / 'parts'}"))
    assert _learning_record(parts) == _learning_record(whole)
    assert _scalars(tmp_path / "parts", name) == _scalars(tmp_path / "whole", name)


@pytest.mark.slow
def test_kill_9_at_a_random_point_then_resume_is_the_uninterrupted_run(tmp_path):
    mine = {"logger.backend": "csv", "logger.interval_frames": 512, "checkpoint.interval_frames": 512,
            "eval.interval_frames": 1024, "collector.total_frames": 6144}  # fmt: skip
    base = [o for o in SMOKE if o.split("=")[0] not in mine] + [f"{key}={value}" for key, value in mine.items()]
    command = [sys.executable, str(RECIPES / "dqn.py"), "--config-name", "task2_static_q", *base]
    env = dict(os.environ, WANDB_SILENT="true")
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    subprocess.run([*command, f"run_dir={whole}"], env=env, capture_output=True, check=True, timeout=300)

    process = subprocess.Popen([*command, f"run_dir={killed}"], env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 120
    while not list((killed / "checkpoint").glob("checkpoint-*/checksums.json")):
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(random.Random().uniform(0.0, 1.0))  # anywhere: mid-batch, mid-update, mid-log or mid-checkpoint
    process.kill()
    process.wait()
    subprocess.run([*command, f"run_dir={killed}", "resume=true"], env=env, capture_output=True, check=True,
                   timeout=300)  # fmt: skip
    metrics = [json.loads((run / "metrics.json").read_text()) for run in (whole, killed)]
    assert _learning_record(metrics[1]) == _learning_record(metrics[0])
    assert _scalars(killed, "task2_static_q") == _scalars(whole, "task2_static_q")
