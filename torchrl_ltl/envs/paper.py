"""The paper's 10×10 grid worlds (go-to-goal; Task 1 / Task 2 with static or dynamic events) and settings."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType

from ..defaults import DEFAULT_REWARD, DEFAULT_REWARD_MODE
from ..errors import ConfigError
from .gridworld import DYNAMIC_MODELS, Cell, GridWorld, dynamic_events
from .plpomdp import PLPOMDP

__all__ = ["GOAL_MAP", "PAPER_GRIDWORLDS", "PaperSetting", "TASK_MAP", "paper_gridworld", "paper_setting"]

#: Go-to-goal: five 2×2 obstacle blocks, start area ``a`` bottom left, goal ``b`` top right.
GOAL_MAP = """
. . . . B B . . b b
. . . . B B . . b b
. . . . . . . . . .
. . . . . . . . . .
B B . . B B . . B B
B B . . B B . . B B
. . . . . . . . . .
. . . . . . . . . .
a a . . B B . . . .
a a . . B B . . . .
"""

#: Task 1 / Task 2: obstacles top left and bottom right, ``b`` top right, trap ``c`` centre, ``a`` bottom left.
TASK_MAP = """
B B . . . . . . b b
B B . . . . . . b b
. . . . . . . . . .
. . . . . . . . . .
. . . . c c . . . .
. . . . c c . . . .
. . . . . . . . . .
. . . . . . . . . .
a a . . . . . . B B
a a . . . . . . B B
"""

_STATIC = {"a": Cell("a"), "b": Cell("b"), "c": Cell("c", trap=True)}


@dataclass(frozen=True)
class PaperSetting:
    """What the paper used on one map, for recipes to read (``model.metadata["paper"]``).

    Attributes:
        name: the :func:`paper_gridworld` name.
        formula: the LTL task studied on this map (Task 2 on the task maps).
        tasks: every task the paper runs on this map, by name (treat as read-only).
        gamma: discount factor.
        max_steps: steps per episode.
        episodes: training episodes.
        reward: reward of an accepting transition.
        reward_mode: the product reward mode (:data:`~torchrl_ltl.automata.REWARD_MODES`) that rewards the
            task as the paper means it on the automaton of ``LDGBA.from_ltl(formula)``: ``frontier``,
            because Spot keeps generalized acceptance (``GF(a & F b)`` is one state with a set for ``a`` and
            one for ``b``); with a single acceptance set it is the paper's ``accepting`` reward.
        start: the training start distribution, as :class:`GridWorld`'s ``start``.
        eval_start: the cell the paper's verification runs start from, if stated.
        dynamic: the dynamic-event model of this world (``None`` for static events).
        curve_block: episodes per point of the paper's training curves (``paper_score``'s ``block``): single
            episodes for go-to-goal, 10-episode means for the tasks.
        notes: what a reader comparing with the paper should know.
    """

    name: str
    formula: str
    tasks: Mapping[str, str]
    gamma: float
    max_steps: int
    episodes: int
    reward: float = DEFAULT_REWARD
    reward_mode: str = DEFAULT_REWARD_MODE
    start: str = "free"
    eval_start: tuple[int, int] | None = None
    dynamic: str | None = None
    curve_block: int = 10
    notes: str = field(default="", compare=False)


_TASKS = {"task1": "(GF a | GF b) & G !c", "task2": "GF(a & F b) & G !c"}

#: The paper's settings per map name; ``"task_dynamic"`` is listed with its default dynamic model.
PAPER_GRIDWORLDS: Mapping[str, PaperSetting] = MappingProxyType(
    {
        "goal": PaperSetting(
            name="goal",
            formula="GF b",
            tasks={"goal": "GF b"},
            gamma=0.98,
            max_steps=500,
            episodes=1_000,
            start="a",
            curve_block=1,
            notes="The paper rewards every step spent in b; GF b with reward 10 per accepting transition is that.",
        ),
        "task": PaperSetting(
            name="task",
            formula=_TASKS["task2"],
            tasks=dict(_TASKS),
            gamma=0.99,
            max_steps=600,
            episodes=15_000,
            eval_start=(4, 7),
        ),
        "task_dynamic": PaperSetting(
            name="task_dynamic",
            formula=_TASKS["task2"],
            tasks={"task2": _TASKS["task2"]},
            gamma=0.99,
            max_steps=600,
            episodes=15_000,
            eval_start=(4, 7),
            dynamic="swap",
            notes="The paper's numbers for dynamic events were produced with the 'suppress' model.",
        ),
    }
)


def paper_setting(name: str, dynamic: str | None = None) -> PaperSetting:
    """The :class:`PaperSetting` of a paper map without building it (see :func:`paper_gridworld`)."""
    if name not in PAPER_GRIDWORLDS:
        raise ConfigError(f"unknown paper grid world {name!r}; choose one of {list(PAPER_GRIDWORLDS)}.")
    setting = PAPER_GRIDWORLDS[name]
    if dynamic is None:
        return setting
    if setting.dynamic is None:
        raise ConfigError(f"dynamic={dynamic!r} applies only to 'task_dynamic'; {name!r} has static events.")
    if dynamic not in DYNAMIC_MODELS:
        raise ConfigError(f"dynamic={dynamic!r} is not one of {list(DYNAMIC_MODELS)}.")
    return replace(setting, dynamic=dynamic)


def paper_gridworld(
    name: str,
    *,
    dynamic: str | None = None,
    start: str | tuple[int, int] | Sequence[tuple[int, int]] | None = None,
    rewards: Mapping[str, float] | None = None,
) -> PLPOMDP:
    """One of the paper's 10×10 grid worlds, as a :class:`PLPOMDP` (exact maps: :data:`GOAL_MAP`, :data:`TASK_MAP`).

    Motion noise 0.9 / 0.05 / 0.05, observation noise 0.9 on the true cell, features one-hot row ++
    one-hot column. ``model.metadata["paper"]`` is the map's :class:`PaperSetting` (formula, γ, episode
    length...) and ``model.metadata["grid"]`` the :class:`GridWorld` (cells, rendering).

    Args:
        name: ``"goal"`` (go-to-goal: start uniform over ``a``, goal ``b``, aps ``a, b``), ``"task"``
            (Task 1 / Task 2 map with static events, ``c`` an absorbing trap, aps ``a, b, c``, start
            uniform over cells neither trap nor obstacle) or ``"task_dynamic"`` (the same with dynamic
            events of probability 0.9).
        dynamic: for ``"task_dynamic"`` only: ``"swap"`` (default, the paper's definition: at an ``a``
            cell ``a`` occurs w.p. 0.9 and ``b`` w.p. 0.1, symmetrically at ``b``) or ``"suppress"`` (the
            authors' code, which produced the paper's dynamic-event numbers: the cell's own event w.p.
            0.9, no event w.p. 0.1). The two differ a lot: under ``swap`` an agent can finish a→b rounds
            without leaving the ``a`` area. Compare with the paper's dynamic numbers under ``suppress``.
        start: override the training start distribution (e.g. ``(4, 7)``, the paper's verification
            start), in :class:`GridWorld`'s format.
        rewards: optional world reward ``{character: reward}`` (e.g. ``{"b": 10.0}`` for a plain
            go-to-goal POMDP without an automaton). Leave ``None`` under the LTL product, which adds the
            task's reward itself.

    Examples:
        >>> from torchrl_ltl.envs import paper_gridworld
        >>> model = paper_gridworld("task_dynamic", dynamic="suppress")
        >>> model.num_states, model.aps, model.metadata["paper"].gamma, model.metadata["paper"].dynamic
        (92, ('a', 'b', 'c'), 0.99, 'suppress')
        >>> grid = model.metadata["grid"]
        >>> values, probs = model.label_distribution()
        >>> values[grid.state((8, 0))].tolist(), probs[grid.state((8, 0))].tolist()
        ([0, 1], [0.1, 0.9])
    """
    setting = paper_setting(name, dynamic)
    legend = dict(_STATIC)
    if setting.dynamic is not None:
        legend.update(dynamic_events(["a", "b"], probability=0.9, model=setting.dynamic))
    world = GridWorld(
        GOAL_MAP if name == "goal" else TASK_MAP,
        legend,
        start=setting.start if start is None else start,
        rewards=rewards,
        aps=("a", "b") if name == "goal" else ("a", "b", "c"),
        metadata={"paper": setting},
    )
    return world.model
