"""Loggers: an offline W&B run (no credentials) and the CSV alternative receive config, scalars, figures, model."""

from __future__ import annotations

import pytest

from torchrl_ltl.training import wandb_offline

from .wandb_records import artifacts, config_keys, history, wait_for_exit


def test_offline_wandb_run_folder(recipe, make_cfg, tmp_path, monkeypatch):
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    monkeypatch.setenv("NETRC", str(tmp_path / "no-netrc"))  # no credentials anywhere
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_DIR", str(tmp_path / "wandb-dir"))
    monkeypatch.setenv("WANDB_SILENT", "true")
    assert wandb_offline("auto")
    metrics = recipe.train(make_cfg("task2_static_q", "logger.backend=wandb", "outputs.figures=true"))
    runs = list((tmp_path / "run" / "logs" / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(runs) == 1
    wait_for_exit(runs[0])
    logged = history(runs[0])
    ratios = [e["ratio_to_oracle"] for e in metrics["evaluations"]]
    assert logged["eval/ratio_to_oracle"] == pytest.approx(ratios) and logged["eval/step"] == [128, 256]
    # 5-step returns hold back each env row's last steps: the first update comes with the second batch.
    assert logged["train/step"] == [128, 256] and len(logged["train/loss"]) == 1
    assert logged["final/return_mean"] == pytest.approx([metrics["final"]["return_mean"]])
    assert logged["figures/reward_curve/_type"] == ["image-file"] and logged["figures/path/_type"] == ["image-file"]
    assert {"env", "loss", "optim", "exploration"} <= config_keys(runs[0])
    assert artifacts(runs[0]) == [("task2_static_q-seed0-model", "model")]
    media = runs[0].parent / "files" / "media" / "images" / "figures"
    assert len(list(media.glob("*.png"))) == 2


def test_resumed_offline_wandb_run_is_one_run(recipe, make_cfg, tmp_path, monkeypatch):
    # W&B cannot resume an offline run: the resumed run replaces the folder with one of the same id that
    # replays the checkpoint's record first, so `wandb sync` uploads one run with the whole history.
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    monkeypatch.setenv("NETRC", str(tmp_path / "no-netrc"))
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    recipe.train(make_cfg("task2_static_q", "logger.backend=wandb"))
    (first,) = (tmp_path / "run" / "logs" / "wandb").glob("offline-run-*/run-*.wandb")
    wait_for_exit(first)
    metrics = recipe.train(
        make_cfg("task2_static_q", "logger.backend=wandb", "resume=true", "collector.total_frames=512")
    )
    (resumed,) = (tmp_path / "run" / "logs" / "wandb").glob("offline-run-*/run-*.wandb")
    wait_for_exit(resumed)
    assert resumed.name == first.name  # run-<id>.wandb: the same run id
    logged = history(resumed)
    assert logged["eval/step"] == [128, 256, 384, 512] and logged["train/step"] == [128, 256, 384, 512]
    assert logged["eval/ratio_to_oracle"] == pytest.approx([e["ratio_to_oracle"] for e in metrics["evaluations"]])


def test_csv_logger(recipe, make_cfg, tmp_path):
    metrics = recipe.train(make_cfg("goal_mlp", "logger.backend=csv"))
    scalars = tmp_path / "run" / "logs" / "goal_mlp-seed0" / "scalars"
    rows = [line.split(",") for line in (scalars / "eval" / "ratio_to_oracle.csv").read_text().splitlines()]
    assert [int(step) for step, _ in rows] == [128, 256]
    assert [float(v) for _, v in rows] == pytest.approx([e["ratio_to_oracle"] for e in metrics["evaluations"]])
    assert (scalars / "train" / "epsilon.csv").exists() and (scalars / "final" / "return_mean.csv").exists()
    assert "env: {" in (tmp_path / "run" / "logs" / "goal_mlp-seed0" / "texts" / "hparams0.txt").read_text()


def test_wandb_mode_resolution(monkeypatch, tmp_path):
    monkeypatch.setenv("NETRC", str(tmp_path / "no-netrc"))
    monkeypatch.delenv("WANDB_MODE", raising=False)
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    assert wandb_offline("auto")  # no credentials: offline
    monkeypatch.setenv("WANDB_API_KEY", "x" * 40)
    assert not wandb_offline("auto")  # credentials: online
    monkeypatch.setenv("WANDB_MODE", "offline")
    assert wandb_offline("auto")  # the user asked for offline
    (tmp_path / "netrc").write_text("machine api.wandb.ai login user password " + "y" * 40 + "\n")
    monkeypatch.delenv("WANDB_API_KEY")
    monkeypatch.delenv("WANDB_MODE")
    monkeypatch.setenv("NETRC", str(tmp_path / "netrc"))
    assert not wandb_offline("auto")  # credentials in the netrc file
