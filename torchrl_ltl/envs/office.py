"""The paper's 4 x 4 office as a tabular PL-POMDP: two observation settings, two tasks, gymnasium ids.

The model is read from the same :class:`~torchrl_ltl.envs.OfficeLayout` as the PyBullet office
(:class:`torchrl_ltl.envs.bullet.OfficeBulletEnv`), so states, actions, labels, observation indices and
features agree between the grid abstraction a policy learns on and the robot that executes it. Nothing
here imports pybullet.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import gymnasium
import numpy as np

from ..errors import ConfigError
from ._office_layout import DIRECTIONS, FOUR_DIRECTION, OBSERVATION_SETTINGS, OFFICE_LAYOUT, OfficeLayout
from .gym_adapter import PLPOMDPGymEnv
from .paper import PaperSetting
from .plpomdp import PLPOMDP

__all__ = [
    "OFFICE_GYM_IDS",
    "OFFICE_STARTS",
    "OFFICE_TASKS",
    "OFFICE_TASK_LEGS",
    "OFFICE_TASK_REPEATS",
    "OFFICE_VIOLATION",
    "OfficeSetting",
    "make_office_gym_env",
    "office_model",
    "office_setting",
]

#: The paper's two office tasks (equations ``office_task1`` and ``office_task2``).
OFFICE_TASKS: Mapping[str, str] = MappingProxyType(
    {
        # Fetch documents at the printer and bring them to office a or c, again and again; never enter S.
        "task1": "GF(Print & F(a | c)) & G !S",
        # Printer first, then a or c, then the supply station, once; never enter S.
        "task2": "(!(a | c) U Print) & (!Sply U (a | c)) & F Sply & G !S",
    }
)

#: The legs of one round of each task, in order: a leg is done on reaching any of its rooms. Task 1 repeats its
#: round (``GF``); Task 2 is done after one (then it only has to stay out of ``S``, the violation of both).
OFFICE_TASK_LEGS: Mapping[str, tuple[tuple[str, ...], ...]] = MappingProxyType(
    {"task1": (("Print",), ("a", "c")), "task2": (("Print",), ("a", "c"), ("Sply",))}
)
OFFICE_TASK_REPEATS: Mapping[str, bool] = MappingProxyType({"task1": True, "task2": False})
OFFICE_VIOLATION = "S"

#: Start cell of each task: office ``b`` for Task 1 ("after leaving the initial state, office `b'"),
#: the hallway cell in front of office ``d``'s door for Task 2 ("The TurtleBot starts outside office `d'").
OFFICE_STARTS: Mapping[str, str | tuple[int, int]] = MappingProxyType({"task1": "b", "task2": (3, 1)})

# Both tasks use the default "frontier" reward. Task 1: Spot gives one state with two sets (Print; a | c), where
# "accepting" would pay every step spent in c and "redesign" never pays; the frontier pays the first Print and
# the first a | c of each round. Task 2 has one acceptance set, so "frontier" is "accepting": it pays every step
# of the final loop that avoids S (the paper states no reward for Task 2).


@dataclass(frozen=True)
class OfficeSetting(PaperSetting):
    """The paper's settings for one office run, for recipes to read (``model.metadata["paper"]``).

    A :class:`~torchrl_ltl.envs.PaperSetting` (every field has the same meaning) with the office's extras.

    Attributes:
        start: the start cell of :attr:`task`: a room name or ``(row, col)`` (see :data:`OFFICE_STARTS`).
        observation_setting: ``"four_direction"`` or ``"one_direction"``.
        task: the name in :attr:`tasks` of :attr:`formula`.
        starts: the start cell of every task, by name.
    """

    start: str | tuple[int, int] = "b"
    observation_setting: str = FOUR_DIRECTION
    task: str = "task1"
    starts: Mapping[str, str | tuple[int, int]] = field(default_factory=lambda: dict(OFFICE_STARTS))


def office_setting(setting: str = FOUR_DIRECTION, task: str = "task1") -> OfficeSetting:
    """The :class:`OfficeSetting` of one office run without building the model.

    Args:
        setting: observation setting, ``"four_direction"`` or ``"one_direction"``.
        task: ``"task1"`` or ``"task2"`` (see :data:`OFFICE_TASKS`).

    Examples:
        >>> from torchrl_ltl.envs import office_setting
        >>> s = office_setting("one_direction", "task2")
        >>> s.formula, s.gamma, s.max_steps, s.episodes, s.start
        ('(!(a | c) U Print) & (!Sply U (a | c)) & F Sply & G !S', 0.99, 300, 10000, (3, 1))
    """
    if setting not in OBSERVATION_SETTINGS:
        raise ConfigError(f"observation setting {setting!r} is not one of {list(OBSERVATION_SETTINGS)}.")
    if task not in OFFICE_TASKS:
        raise ConfigError(f"office task {task!r} is not one of {list(OFFICE_TASKS)}.")
    return OfficeSetting(
        name=f"office_{setting}",
        formula=OFFICE_TASKS[task],
        tasks=dict(OFFICE_TASKS),
        # The paper: "The other computation settings are the same as in Section 5a" (the grid tasks, γ 0.99).
        gamma=0.99,
        max_steps=300,
        episodes=10_000,
        start=OFFICE_STARTS[task],
        observation_setting=setting,
        task=task,
        notes=(
            "Start cells come from the paper's path descriptions (office b for Task 1, outside office d for "
            "Task 2). The paper pays Task 1 with its redesigned reward on a hand-drawn automaton; on Spot's "
            "one-state, two-set automaton 'frontier' pays Print and the delivery of each round instead. The "
            "paper states no reward for Task 2."
        ),
    )


def _state_names(layout: OfficeLayout) -> tuple[str, ...]:
    names = []
    for cell in range(layout.num_cells):
        row, col = layout.cell_coords(cell)
        room = layout.room_of(cell)
        names.append(f"({row}, {col})" if room is None else f"{room} ({row}, {col})")
    return tuple(names)


def office_model(
    setting: str = FOUR_DIRECTION,
    *,
    task: str = "task1",
    move_success: float = 0.9,
    start: str | int | tuple[int, int] | None = None,
    layout: OfficeLayout = OFFICE_LAYOUT,
) -> PLPOMDP:
    """The office grid abstraction as a :class:`PLPOMDP`, from the same layout as the PyBullet office.

    States are the cells (index ``row * 4 + col``); actions ``up, down, right, left``; the commanded open
    direction is taken with probability ``move_success`` and the other open directions share the rest (which
    stays where none is open), a command into a wall stays with probability ``move_success``
    (:meth:`OfficeLayout.transition_matrix`).
    Labels are the rooms ``a, b, c, d, S, Print, Sply`` (static events). Observations:

    - ``"four_direction"``: the cell's (N, W, S, E) elements, deterministic; 13 distinct observations,
      features four one-hots over ``hallway, wall, door, window`` (16 floats).
    - ``"one_direction"``: the element in one uniformly drawn direction of the office with tables, paints
      and flowers; 7 observations, one-hot features.

    The world has no reward of its own; the task's reward comes from the product with its automaton.
    ``model.metadata["paper"]`` is the run's :class:`OfficeSetting`, ``model.metadata["layout"]`` the layout.

    Args:
        setting: observation setting, ``"four_direction"`` or ``"one_direction"``.
        task: ``"task1"`` or ``"task2"``: picks the paper's start cell and ``metadata["paper"].formula``.
        move_success: probability of executing the commanded direction; ``1.0`` turns motion noise off.
        start: start cell (a room name, ``(row, col)`` or a state index) instead of the task's.
        layout: the office table.

    Examples:
        >>> from torchrl_ltl.envs import office_model
        >>> model = office_model("four_direction")
        >>> model.num_states, model.num_actions, model.num_observations, model.num_features
        (16, 4, 13, 16)
        >>> model.aps, model.state_names[int(model.initial.argmax())]
        (('a', 'b', 'c', 'd', 'S', 'Print', 'Sply'), 'b (1, 0)')
        >>> model.transitions[5, 2].nonzero().flatten().tolist()  # hallway (1, 1), right: all four ways open
        [1, 4, 6, 9]
        >>> office_model("one_direction", task="task2").metadata["paper"].start
        (3, 1)
    """
    paper = office_setting(setting, task)
    if not isinstance(layout, OfficeLayout):
        raise ConfigError(f"layout must be an OfficeLayout, got {type(layout).__name__}.")
    initial = np.zeros(layout.num_cells)
    initial[layout.resolve_cell(paper.start if start is None else start)] = 1.0
    # One static label per cell; the layout's bit order is the model's aps.
    labels = (layout.labels[:, None].copy(), np.ones((layout.num_cells, 1)))  # copy: the layout is read-only
    return PLPOMDP(
        layout.transition_matrix(move_success),
        layout.observation_matrix(setting),
        labels,
        initial,
        layout.observation_features(setting),
        aps=layout.aps,
        action_names=DIRECTIONS,
        observation_names=layout.observation_names(setting),
        state_names=_state_names(layout),
        metadata={"paper": paper, "layout": layout, "observation_setting": setting},
    )


#: Registered gymnasium ids -> observation setting; ``gymnasium.make(id, task="task2")`` picks the task.
OFFICE_GYM_IDS: Mapping[str, str] = MappingProxyType(
    {"torchrl_ltl/Office4Dir-v0": "four_direction", "torchrl_ltl/Office1Dir-v0": "one_direction"}
)


def make_office_gym_env(
    setting: str = FOUR_DIRECTION,
    *,
    task: str = "task1",
    move_success: float = 0.9,
    start: str | int | tuple[int, int] | None = None,
    render_mode: str | None = None,
) -> PLPOMDPGymEnv:
    """The registered entry point: :class:`~torchrl_ltl.envs.PLPOMDPGymEnv` of :func:`office_model`.

    Examples:
        >>> import gymnasium
        >>> env = gymnasium.make("torchrl_ltl:torchrl_ltl/Office1Dir-v0")  # "module:id": no import needed
        >>> observation, info = env.reset(seed=0)
        >>> observation.shape, info["state"], info["label_names"], env.spec.max_episode_steps
        ((7,), 4, ('b',), 300)
    """
    model = office_model(setting, task=task, move_success=move_success, start=start)
    return PLPOMDPGymEnv(model, render_mode=render_mode)


def _register_gym_envs() -> None:
    for env_id, setting in OFFICE_GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=f"{__name__}:make_office_gym_env",
                max_episode_steps=office_setting(setting).max_steps,
                kwargs={"setting": setting},
            )


_register_gym_envs()
