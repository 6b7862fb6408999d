"""The experiment layer under the recipes: typed configs, builders, the one training loop, checkpoints, loggers.

A recipe (``recipes/*.py``) reads top to bottom: :func:`load_config` turns the composed Hydra config into a
checked :class:`DQNConfig` / :class:`WarehouseConfig`; :func:`start_run` sets threads, seeds and the run
folder (and finds the checkpoint to resume from); the builders make the world, envs, replay buffer,
collector and :class:`DQNLearner`; :class:`Trainer` runs the loop (logging through :class:`RunLogger`,
checkpoints on ``torchrl.checkpoint`` through :class:`RunCheckpoint`, the best evaluated policy kept).
Importing this package registers the recipes' schemas in Hydra's ConfigStore.
"""

from __future__ import annotations

from .builders import annealing_frames, make_replay_buffer, make_schedule
from .checkpoint import (
    BEST_POLICY,
    CHECKPOINT_DIR,
    FilledReplayBufferAdapter,
    RunCheckpoint,
    load_best_policy,
    save_best_policy,
)
from .collectors import COLLECTOR_KINDS, CollectorState, EnvFactory, as_env_time, make_collector, worker_seeds
from .commands import reproduce_command
from .configs import (
    OFFICE,
    BulletOfficeConfig,
    CheckpointConfig,
    CollectorConfig,
    DQNConfig,
    EnvConfig,
    EvalConfig,
    ExperimentConfig,
    ExplorationConfig,
    LoggerConfig,
    LossConfig,
    NetworkConfig,
    OptimConfig,
    OutputsConfig,
    ReplayConfig,
    WarehouseConfig,
    WarehouseEnvConfig,
    WarehouseNetworkConfig,
    register_configs,
)
from .exploration import EPSILON_SCHEDULES, EpsilonSchedule
from .learner import DQNLearner, LearnerGroup
from .loggers import LOGGER_BACKENDS, WANDB_MODES, RunLogger, wandb_credentials_available, wandb_offline
from .loop import Trainer, TrainResult, describe, flat_scalars
from .n_step import NStepTermination
from .run import RunStart, exit_code, report, start_run
from .seeding import seed_everything
from .shaping import AutomatonShaping, automaton_potential, make_automaton_shaping
from .sink_penalty import SinkPenalty
from .state_prediction import StatePrediction
from .threads import torch_threads
from .validation import config_dict, flatten, load_config
from .worlds import (
    make_task_env,
    make_warehouse_stack,
    run_length,
    task_world,
    task_yardstick,
    warehouse_world,
    window_features,
)

register_configs()

__all__ = [
    "AutomatonShaping",
    "SinkPenalty",
    "StatePrediction",
    "NStepTermination",
    "automaton_potential",
    "make_automaton_shaping",
    "BEST_POLICY",
    "BulletOfficeConfig",
    "COLLECTOR_KINDS",
    "CHECKPOINT_DIR",
    "CheckpointConfig",
    "CollectorConfig",
    "CollectorState",
    "DQNConfig",
    "DQNLearner",
    "EPSILON_SCHEDULES",
    "EnvFactory",
    "EnvConfig",
    "EpsilonSchedule",
    "EvalConfig",
    "ExperimentConfig",
    "ExplorationConfig",
    "FilledReplayBufferAdapter",
    "LOGGER_BACKENDS",
    "LearnerGroup",
    "LoggerConfig",
    "LossConfig",
    "NetworkConfig",
    "OFFICE",
    "OptimConfig",
    "OutputsConfig",
    "ReplayConfig",
    "RunCheckpoint",
    "RunLogger",
    "RunStart",
    "TrainResult",
    "Trainer",
    "WANDB_MODES",
    "WarehouseConfig",
    "WarehouseEnvConfig",
    "WarehouseNetworkConfig",
    "annealing_frames",
    "as_env_time",
    "config_dict",
    "describe",
    "exit_code",
    "flat_scalars",
    "flatten",
    "load_best_policy",
    "load_config",
    "make_collector",
    "make_replay_buffer",
    "make_schedule",
    "make_task_env",
    "window_features",
    "make_warehouse_stack",
    "register_configs",
    "report",
    "reproduce_command",
    "run_length",
    "save_best_policy",
    "seed_everything",
    "start_run",
    "task_world",
    "task_yardstick",
    "torch_threads",
    "wandb_credentials_available",
    "wandb_offline",
    "warehouse_world",
    "worker_seeds",
]
