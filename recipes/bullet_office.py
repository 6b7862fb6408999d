"""Run an office policy on the PyBullet TurtleBot: task rounds, violations, the robot's path and an animation.

Usage (from the repository root):
    python recipes/bullet_office.py run_dir=runs/office_task1_4dir/seed0        # the run's model.pt
    python recipes/bullet_office.py run_dir=... policy=best                     # its best evaluated policy
    python recipes/bullet_office.py run_dir=... policy=checkpoint               # its newest checkpoint
    python recipes/bullet_office.py policy=oracle experiment=office_task1_4dir  # the exact oracle
    python recipes/bullet_office.py run_dir=... steps=600 success=1.0 logger.backend=csv

The policy is a network trained by ``recipes/dqn.py`` on the tabular office, or the oracle of that office (it
reads the privileged ``"state"`` and ``"q"``). The robot's world is ``OfficeBulletEnv`` seen through
``as_torchrl_env``, behind the transforms ``recipes/dqn.py`` builds from the run's config, so the network reads
exactly the keys it was trained on. Every action is a real drive of the robot (about 65 ms of wall time).
Outputs in ``output_dir``: ``path.png`` (the robot's path over the overhead image, coloured by the leg of the
task), ``animation.gif`` (the first actions), ``metrics.json`` (accepting transitions, violations = moves into
``S``, rounds, reward); the logger (W&B, offline without credentials, or CSV) receives the same.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from torchrl.objectives import DQNLoss
from tqdm import tqdm

from torchrl_ltl.envs import OFFICE_TASK_LEGS, OFFICE_TASK_REPEATS, OFFICE_VIOLATION
from torchrl_ltl.envs.bullet import OfficeBulletEnv, bullet_product_env, plot_office_path, save_animation
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.evaluation import Oracle
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.training import (
    OFFICE,
    BulletOfficeConfig,
    DQNConfig,
    RunCheckpoint,
    RunLogger,
    config_dict,
    load_best_policy,
    load_config,
    make_task_env,
    seed_everything,
    task_world,
    window_features,
)

CONFIG_DIR = Path(__file__).resolve().parent / "config"


# ---------------------------------------------------------------------------------------------- config
def check_sources(cfg: BulletOfficeConfig) -> None:
    """The run folder or experiment named in the config exists and holds what the policy needs."""
    if cfg.run_dir is not None:
        run_dir = Path(cfg.run_dir)
        if not run_dir.is_dir():
            raise ConfigError(f"run_dir={cfg.run_dir!r} is not a folder; pass a run folder of recipes/dqn.py.")
        needs = {"model": ["model.pt"], "best": ["best_policy"], "checkpoint": ["checkpoint"],
                 "oracle": ["model.pt", "checkpoint"]}  # fmt: skip
        if not any((run_dir / name).exists() for name in needs[str(cfg.policy)]):
            raise ConfigError(
                f"run_dir={cfg.run_dir!r} has no {' or '.join(needs[str(cfg.policy)])} for policy={cfg.policy} "
                "(model.pt: when a run ends; best_policy/: at its first evaluation; checkpoint/: at a checkpoint)."
            )
    if cfg.experiment is not None and not (CONFIG_DIR / f"{cfg.experiment}.yaml").is_file():
        raise ConfigError(f"experiment={cfg.experiment!r}: no recipes/config/{cfg.experiment}.yaml.")


def training_config(cfg: BulletOfficeConfig) -> DQNConfig:
    """The recipes/dqn.py config of the run (or experiment): world, task, transforms and network."""
    if cfg.run_dir is None:
        record = _compose(cfg.experiment)
    elif (Path(cfg.run_dir) / "model.pt").is_file():
        record = torch.load(Path(cfg.run_dir) / "model.pt", weights_only=False, map_location="cpu")["config"]
    else:
        record = RunCheckpoint.read(RunCheckpoint.newest_usable(cfg.run_dir), "config")
    run_cfg = load_config(record, DQNConfig)
    if run_cfg.env.world != OFFICE:
        raise ConfigError(
            f"the run's env.world is '{run_cfg.env.world}': bullet_office runs office policies (env.world=office, "
            "e.g. recipes/dqn.py --config-name office_task1_4dir)."
        )
    return run_cfg


def _compose(experiment: str) -> DictConfig:
    """An experiment config of recipes/config, composed by Hydra as recipes/dqn.py would."""
    if GlobalHydra.instance().is_initialized():  # inside this script's own @hydra.main: same config folder
        return compose(config_name=experiment)
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose(config_name=experiment)


# ---------------------------------------------------------------------------------------------- policy and env
def make_policy(cfg: BulletOfficeConfig, run_cfg: DQNConfig, tabular_env, model, setting, ldgba):
    """The greedy trained actor (wired to the training env's specs, weights of ``cfg.policy``) or the oracle's."""
    if cfg.policy == "oracle":
        oracle = Oracle(model, ldgba, gamma=setting.gamma, reward=run_cfg.env.reward,
                        reward_mode=str(run_cfg.env.reward_mode))  # fmt: skip
        return oracle.policy()
    actor = make_q_actor(str(run_cfg.network.kind), tabular_env, **run_cfg.network.sizes(),
                         observation_features=window_features(run_cfg.env, model))  # fmt: skip
    if cfg.policy == "model":
        actor.load_state_dict(
            torch.load(Path(cfg.run_dir) / "model.pt", weights_only=False, map_location="cpu")["actor"]
        )
    elif cfg.policy == "best":
        load_best_policy(cfg.run_dir, actor)
    else:  # the newest checkpoint's learner: its loss holds the online network, the actor's parameters
        learners = RunCheckpoint.read(RunCheckpoint.newest_usable(cfg.run_dir), "learners")["learners"]
        DQNLoss(actor, delay_value=True).load_state_dict(learners[0]["loss"])
    return actor


# ---------------------------------------------------------------------------------------------- run
def drive(env: TransformedEnv, bullet: OfficeBulletEnv, policy, cfg: BulletOfficeConfig, legs, repeated: bool):
    """``cfg.steps`` greedy steps; a done episode (a violation) restarts at the start cell.

    Returns the per-step data (``TensorDict [T]``), the robot's path of every episode as segments
    ``(points [K, 2], leg)`` (one per action, ``leg`` = the leg of the task the robot was on), the GIF frames
    and the completed rounds.
    """
    aps = bullet.aps
    leg_bits = [sum(1 << aps.index(room) for room in leg) for leg in legs]
    steps, episodes, frames = [], [[]], []
    rounds, leg = 0, 0
    keys = ["action", *[("next", k) for k in ("label", "state", "q", "accepting", "reward", "done", "epsilon_step")]]
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        td = env.reset()
        for t in tqdm(range(cfg.steps), desc="PyBullet", unit="step", disable=not cfg.progress):
            if t == cfg.animation.actions and bullet.record_every is not None:
                frames += bullet.frames  # the GIF is complete: stop rendering
                bullet.record_every, bullet.frames = None, []
            first = len(bullet.path) - 1
            td = env.step(policy(td))
            steps.append(td.select(*keys).clone())
            episodes[-1].append((np.asarray(bullet.path[first:]), leg))
            label = int(td["next", "label"])
            if not bool(td["next", "epsilon_step"]) and leg < len(legs) and label & leg_bits[leg]:
                leg += 1
                if leg == len(legs):
                    rounds += 1
                    leg = 0 if repeated else leg
            if bool(td["next", "done"]):
                frames += bullet.frames  # reset clears the env's frames
                td, leg = env.reset(), 0
                episodes.append([])
            else:
                td = step_mdp(td)
    frames += bullet.frames
    if not episodes[-1]:
        episodes.pop()
    return torch.stack(steps).contiguous(), episodes, frames, rounds


def _output_dir(cfg: BulletOfficeConfig) -> Path:
    if cfg.output_dir is not None:
        folder = Path(cfg.output_dir)
    elif cfg.run_dir is not None:
        folder = Path(cfg.run_dir) / f"bullet_{cfg.policy}"
    else:
        folder = Path("runs/bullet_office") / cfg.experiment / str(cfg.policy)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def run(cfg: DictConfig) -> dict:
    """Runs the policy in PyBullet; returns the metrics also written to ``output_dir/metrics.json``."""
    wall_start = time.perf_counter()
    cfg = load_config(cfg, BulletOfficeConfig)
    check_sources(cfg)
    torch.set_num_threads(cfg.threads)
    seed_everything(cfg.seed)
    run_cfg = training_config(cfg)
    model, setting, ldgba = task_world(run_cfg.env)
    # The training env of the run, one row: the source of the transforms and of the actor's specs.
    tabular_env = make_task_env(run_cfg.env, model, ldgba, num_envs=1, max_steps=setting.max_steps, seed=cfg.seed,
                                memory=run_cfg.network.memory())  # fmt: skip
    policy = make_policy(cfg, run_cfg, tabular_env, model, setting, ldgba)
    # The PyBullet office behind a copy of the training env's transforms (product, window, history).
    bullet = OfficeBulletEnv(str(run_cfg.env.observation_setting), start=setting.start, success=cfg.success,
                             render_size=cfg.image_size,
                             record_every=cfg.animation.record_every if cfg.animation.actions else None)  # fmt: skip
    env = bullet_product_env(tabular_env, bullet, seed=cfg.seed)
    task, legs = run_cfg.env.task, OFFICE_TASK_LEGS[run_cfg.env.task]

    output_dir = _output_dir(cfg)
    data, episodes, frames, rounds = drive(env, bullet, policy, cfg, legs, OFFICE_TASK_REPEATS[task])
    moves = ~data["next", "epsilon_step"].reshape(-1)
    entered_s = (data["next", "label"] & (1 << bullet.aps.index(OFFICE_VIOLATION))).bool() & moves
    metrics = {
        "policy": str(cfg.policy),
        "source": cfg.run_dir or cfg.experiment,
        "experiment": run_cfg.name,
        "observation_setting": str(run_cfg.env.observation_setting),
        "task": task,
        "formula": setting.formula,
        "seed": cfg.seed,
        "success": cfg.success,
        "steps": cfg.steps,
        "moves": int(moves.sum()),
        "episodes": len(episodes),
        "accepting": int(data["next", "accepting"].sum()),
        "violations": int(entered_s.sum()),
        "rounds": rounds,
        "reward": float(data["next", "reward"].sum()),
        "cells": data["next", "state"].tolist(),  # the robot's cell after each step, as PyBullet senses it
    }
    title = (f"{run_cfg.name}, {cfg.policy}: {metrics['moves']} moves, {rounds} rounds, "
             f"{metrics['violations']} violations")  # fmt: skip
    figure = plot_office_path(bullet, episodes, legs, title=title)
    figure.savefig(output_dir / "path.png", dpi=100)
    metrics["image"] = str(output_dir / "path.png")
    if frames:
        metrics["animation"] = save_animation(frames, output_dir / "animation.gif", fps=cfg.animation.fps)
    metrics["wall_seconds"] = time.perf_counter() - wall_start
    env.close()

    logger = RunLogger(str(cfg.logger.backend), exp_name=f"{cfg.name}-{run_cfg.name}-{cfg.policy}",
                       log_dir=output_dir / "logs", project=cfg.logger.project, mode=str(cfg.logger.mode),
                       config=config_dict(cfg))  # fmt: skip
    scalars = ("moves", "episodes", "accepting", "violations", "rounds", "reward", "wall_seconds")
    logger.log({f"bullet/{k}": metrics[k] for k in scalars}, step=cfg.steps)
    logger.log_figure("bullet/path", output_dir / "path.png", step=cfg.steps)
    if frames:
        logger.log_figure("bullet/animation", output_dir / "animation.gif", step=cfg.steps)
    logger.close()
    with open(output_dir / "metrics.json", "w") as f:
        json.dump(metrics, f, indent=1)
    return metrics


@hydra.main(config_path="config", config_name="bullet_office", version_base="1.3")
def main(cfg: DictConfig) -> None:
    metrics = run(cfg)
    keys = ("experiment", "policy", "moves", "episodes", "accepting", "violations", "rounds", "reward", "image")
    print(json.dumps({k: metrics[k] for k in keys} | {"wall_seconds": round(metrics["wall_seconds"], 1)}))


if __name__ == "__main__":
    main()
