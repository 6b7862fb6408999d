"""PyBullet office: a TurtleBot-like robot executing the 4 x 4 office abstraction's actions."""

from __future__ import annotations

import gymnasium as _gym

from .._office_layout import (
    DIRECTIONS,
    ELEMENT_CODES,
    ELEMENTS,
    FOUR_DIRECTION,
    OBSERVATION_DIRECTIONS,
    OBSERVATION_SETTINGS,
    OFFICE_APS,
    OFFICE_LAYOUT,
    ONE_DIRECTION,
    OfficeLayout,
)
from ._controller import ControllerGains, NavigationController
from ._env import STAY, OfficeBulletEnv
from ._render import OverheadCamera, draw_path, plot_office_path, save_animation
from ._robot import TURTLEBOT_URDF, TurtleBot
from ._scene import ROOM_COLOURS, OfficeGeometry, OfficeScene, SensorReading
from ._torchrl import as_torchrl_env, bullet_product_env

#: ``gymnasium.make(OFFICE_BULLET_ID, **kwargs)`` (or TorchRL's ``GymEnv``) builds an :class:`OfficeBulletEnv`.
OFFICE_BULLET_ID = "torchrl_ltl/OfficeBullet-v0"
if OFFICE_BULLET_ID not in _gym.registry:
    _gym.register(OFFICE_BULLET_ID, entry_point="torchrl_ltl.envs.bullet._env:OfficeBulletEnv")

__all__ = [
    "ControllerGains",
    "DIRECTIONS",
    "ELEMENTS",
    "ELEMENT_CODES",
    "FOUR_DIRECTION",
    "NavigationController",
    "OBSERVATION_DIRECTIONS",
    "OBSERVATION_SETTINGS",
    "OFFICE_APS",
    "OFFICE_BULLET_ID",
    "OFFICE_LAYOUT",
    "ONE_DIRECTION",
    "OfficeBulletEnv",
    "OfficeGeometry",
    "OfficeLayout",
    "OfficeScene",
    "OverheadCamera",
    "ROOM_COLOURS",
    "STAY",
    "SensorReading",
    "TURTLEBOT_URDF",
    "TurtleBot",
    "as_torchrl_env",
    "bullet_product_env",
    "draw_path",
    "plot_office_path",
    "save_animation",
]
