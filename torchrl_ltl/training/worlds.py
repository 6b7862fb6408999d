"""The recipes' worlds, tasks and product envs, from their ``env`` config sections."""

from __future__ import annotations

import dataclasses
from typing import Any

import torch
from torchrl.envs import TransformedEnv

from ..automata import LDGBA, authors_automaton
from ..envs import (
    PLPOMDP,
    WAREHOUSE_EPISODES,
    PaperSetting,
    Warehouse,
    make_product_env,
    make_warehouse_env,
    office_model,
    office_setting,
    paper_gridworld,
    paper_setting,
    warehouse_automaton,
)
from ..errors import ConfigError
from ..evaluation import Oracle, belief_yardstick, yardstick_skip_reason
from .configs import OFFICE, DQNConfig, EnvConfig, WarehouseConfig, WarehouseEnvConfig
from .threads import torch_threads

__all__ = [
    "make_task_env",
    "make_warehouse_stack",
    "run_length",
    "task_world",
    "task_yardstick",
    "warehouse_world",
    "window_features",
]


def task_world(cfg: EnvConfig, *, start: Any = None) -> tuple[PLPOMDP, PaperSetting, LDGBA]:
    """The world of ``cfg`` (a paper grid world or the office), its paper setting and the task's automaton.

    The setting's ``gamma`` is the task's discount: ``env.gamma`` where the config gives one, else the paper's.
    ``start`` overrides the world's start distribution (e.g. the cell of the paper's verification runs).

    Examples:
        >>> from torchrl_ltl.training import EnvConfig
        >>> model, setting, ldgba = task_world(EnvConfig(world="task", task="task2"))
        >>> setting.formula, setting.max_steps, setting.gamma, ldgba.num_sets
        ('GF(a & F b) & G !c', 600, 0.99, 2)
        >>> task_world(EnvConfig(world="task", task="task2", gamma=0.9))[1].gamma
        0.9
    """
    if cfg.world == OFFICE:
        model = office_model(str(cfg.observation_setting), task=cfg.task, start=start)
    else:
        model = paper_gridworld(str(cfg.world), dynamic=None if cfg.dynamic is None else str(cfg.dynamic), start=start)
    setting = model.metadata["paper"]
    if cfg.gamma is not None:
        setting = dataclasses.replace(setting, gamma=cfg.gamma)
    if cfg.automaton == "authors":
        ldgba = authors_automaton(cfg.task, model.aps)
    else:
        ldgba = LDGBA.from_ltl(setting.tasks.get(cfg.task, cfg.task), aps=model.aps)
    return model, setting, ldgba


def run_length(config: DQNConfig | WarehouseConfig) -> int:
    """The run's length: ``collector.total_frames``, or the paper's episodes × episode length when null.

    Examples:
        >>> from torchrl_ltl.training import DQNConfig, load_config
        >>> run_length(load_config({"collector": {"total_frames": None}}, DQNConfig))  # Task 2: 15,000 x 600
        9000000
    """
    if config.collector.total_frames is not None:
        return config.collector.total_frames
    env = config.env
    if isinstance(env, WarehouseEnvConfig):
        return WAREHOUSE_EPISODES * env.max_steps
    if env.world == OFFICE:
        setting = office_setting(str(env.observation_setting), task=env.task)
    else:
        setting = paper_setting(str(env.world), dynamic=None if env.dynamic is None else str(env.dynamic))
    return setting.episodes * (env.max_steps or setting.max_steps)


def make_task_env(
    cfg: EnvConfig, model: PLPOMDP, ldgba: LDGBA, *, num_envs: int, max_steps: int, seed: int,
    device: torch.device | str = "cpu", memory: tuple[int, int] | None = None,
) -> TransformedEnv:  # fmt: skip
    """The product env of ``cfg``: world × automaton, observation window and history (and, with ``memory``, the
    state of a recurrent network: ``NetworkConfig.memory()``)."""
    return make_product_env(
        model,
        ldgba,
        num_envs=num_envs,
        obs_window=cfg.obs_window,
        history=None if cfg.history is None else str(cfg.history),
        history_size=None if cfg.history is None else cfg.history_size,
        reward=cfg.reward,
        reward_mode=str(cfg.reward_mode),
        epsilon=str(cfg.epsilon),
        epsilon_prob=cfg.epsilon_prob,
        max_steps=max_steps,
        previous_action=cfg.previous_action,
        window_of=str(cfg.window_of),
        memory=memory,
        seed=seed,
        device=device,
    )


def task_yardstick(cfg: DQNConfig, model: PLPOMDP, ldgba: LDGBA, *, steps: int, oracle: Oracle | None) -> dict:
    """``eval.yardstick``: :func:`~torchrl_ltl.evaluation.belief_yardstick` on the final evaluation's episodes.

    Returns its metrics, or ``{"skipped": why}`` where it is not run (``eval.yardstick=false``, no oracle, or a
    product beyond the exact belief with ``eval.yardstick=null``).

    Raises:
        ConfigError: ``eval.yardstick=true`` on a run it cannot score (the message says why).

    Examples:
        >>> from torchrl_ltl.training import DQNConfig
        >>> cfg = DQNConfig()
        >>> cfg.eval.yardstick = False
        >>> task_yardstick(cfg, *task_world(cfg.env)[::2], steps=600, oracle=None)
        {'skipped': 'eval.yardstick=false'}
    """
    setting = cfg.eval.yardstick
    if setting is False:
        return {"skipped": "eval.yardstick=false"}
    reason = yardstick_skip_reason(model, ldgba, epsilon=str(cfg.env.epsilon), reward_mode=str(cfg.env.reward_mode))
    if reason is None and oracle is None:
        reason = "eval.oracle=false (the yardstick's policy acts on the oracle's Q-values)"
    if reason is not None:
        if setting:
            raise ConfigError(f"eval.yardstick=true: {reason}; set eval.yardstick=null or false.")
        return {"skipped": reason}
    with torch_threads(1):  # belief updates are small ops, as value iteration
        return belief_yardstick(
            model,
            ldgba,
            gamma=oracle.gamma,
            steps=steps,
            episodes=cfg.eval.final_episodes or cfg.eval.episodes,
            seed=cfg.eval.final_seed,
            reward=cfg.env.reward,
            reward_mode=str(cfg.env.reward_mode),
            oracle=oracle,
        )


def window_features(cfg: EnvConfig, model: PLPOMDP) -> torch.Tensor | None:
    """``make_q_actor``'s ``observation_features`` for the env of ``cfg``: the world's feature table when the
    window holds observation ids (``env.window_of=observation_index``), else None."""
    return model.features if str(cfg.window_of) == "observation_index" else None


def warehouse_world(cfg: WarehouseEnvConfig) -> tuple[Warehouse, LDGBA]:
    """The paper's warehouse map with the config's noise, and each agent's task automaton."""
    world = Warehouse(move_success=cfg.move_success, observe_correct=cfg.observe_correct)
    ldgba = warehouse_automaton() if cfg.task is None else LDGBA.from_ltl(cfg.task, aps=world.aps)
    return world, ldgba


def make_warehouse_stack(
    cfg: WarehouseEnvConfig, world: Warehouse, ldgba: LDGBA, *, num_envs: int, seed: int,
    device: torch.device | str = "cpu",
) -> TransformedEnv:  # fmt: skip
    """The warehouse stack: per-agent products, observation windows, q histories and the partner message."""
    return make_warehouse_env(
        num_envs,
        task=ldgba,
        obs_window=cfg.obs_window,
        history_size=cfg.history_size,
        reward=cfg.reward,
        reward_mode=str(cfg.reward_mode),
        max_steps=cfg.max_steps,
        world=world,
        seed=seed,
        device=device,
    )
