"""Worlds: the PL-POMDP model, its batched TorchRL environment, grid worlds, the paper's maps, office, warehouse,
and the product envs (world × task automaton × the agent's memories) built in one call."""

from __future__ import annotations

from ._office_layout import OBSERVATION_SETTINGS, OFFICE_APS, OFFICE_LAYOUT, OfficeLayout
from ._sparse import IndexedNames, SparseTable
from .gridworld import ACTIONS, DEFAULT_LEGEND, DYNAMIC_MODELS, MAX_TABLE_BYTES, MOVES, Cell, GridWorld, dynamic_events
from .gym_adapter import GYM_IDS, PLPOMDPGymEnv, make_paper_gym_env, register_gym_envs
from .hold import HoldWrapper, has_hold_input, steps_rows_apart
from .office import (
    OFFICE_GYM_IDS,
    OFFICE_STARTS,
    OFFICE_TASK_LEGS,
    OFFICE_TASK_REPEATS,
    OFFICE_TASKS,
    OFFICE_VIOLATION,
    OfficeSetting,
    make_office_gym_env,
    office_model,
    office_setting,
)
from .paper import GOAL_MAP, PAPER_GRIDWORLDS, TASK_MAP, PaperSetting, paper_gridworld, paper_setting
from .plpomdp import MAX_DENSE_VIEW_BYTES, PLPOMDP, PROBABILITY_TOLERANCE
from .plpomdp_env import PLPOMDPEnv
from .product_env import HISTORY_KINDS, WINDOW_CONTENTS, make_product_env, make_warehouse_env
from .row_reset import RowResetEnv, reset_done_rows, resets_rows
from .warehouse import (
    BOX_STATUSES,
    WAREHOUSE_ACTIONS,
    WAREHOUSE_EPISODES,
    WAREHOUSE_LEGEND,
    WAREHOUSE_MAP,
    WAREHOUSE_MAX_STEPS,
    WAREHOUSE_TASK,
    Warehouse,
    box_step,
    resolve_moves,
    warehouse_automaton,
)
from .warehouse_env import WarehouseEnv

__all__ = [
    "ACTIONS",
    "BOX_STATUSES",
    "Cell",
    "DEFAULT_LEGEND",
    "DYNAMIC_MODELS",
    "GOAL_MAP",
    "GYM_IDS",
    "GridWorld",
    "HISTORY_KINDS",
    "WINDOW_CONTENTS",
    "HoldWrapper",
    "IndexedNames",
    "MAX_DENSE_VIEW_BYTES",
    "MAX_TABLE_BYTES",
    "MOVES",
    "OBSERVATION_SETTINGS",
    "OFFICE_APS",
    "OFFICE_GYM_IDS",
    "OFFICE_LAYOUT",
    "OFFICE_STARTS",
    "OFFICE_TASKS",
    "OFFICE_TASK_LEGS",
    "OFFICE_TASK_REPEATS",
    "OFFICE_VIOLATION",
    "OfficeLayout",
    "OfficeSetting",
    "PAPER_GRIDWORLDS",
    "PLPOMDP",
    "PLPOMDPEnv",
    "PLPOMDPGymEnv",
    "PROBABILITY_TOLERANCE",
    "PaperSetting",
    "RowResetEnv",
    "SparseTable",
    "TASK_MAP",
    "WAREHOUSE_ACTIONS",
    "WAREHOUSE_LEGEND",
    "WAREHOUSE_EPISODES",
    "WAREHOUSE_MAP",
    "WAREHOUSE_MAX_STEPS",
    "WAREHOUSE_TASK",
    "Warehouse",
    "WarehouseEnv",
    "box_step",
    "dynamic_events",
    "has_hold_input",
    "make_office_gym_env",
    "make_paper_gym_env",
    "make_product_env",
    "make_warehouse_env",
    "office_model",
    "office_setting",
    "paper_gridworld",
    "paper_setting",
    "register_gym_envs",
    "reset_done_rows",
    "resets_rows",
    "resolve_moves",
    "steps_rows_apart",
    "warehouse_automaton",
]
