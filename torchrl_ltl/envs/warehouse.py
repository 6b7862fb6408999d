"""The paper's two-agent warehouse (Section 5c): the map, the world both agents share, the task automaton.

The paper describes but does not draw its 8×8 warehouse in numbers, and no code was published; this map
follows the description. ``#`` are walls, ``P`` immovable packages, ``a`` the pick-up spots (blue in the
paper), ``b`` the drop-off spots on the conveyor belts (green), ``0`` and ``1`` the agents' start cells,
``.`` free floor::

         0 1 2 3 4 5 6 7
      0  a . # # # # . b      a single-lane aisle (row 1, columns 2-5) joins the pick-up corner
      1  a . . . . . . b      to the conveyor; the way round through row 5 is 8 moves longer,
      2  . . # P P # . .      so agents travelling in opposite directions must wait or detour
      3  . . # P P # . .
      4  . . # # # # . .
      5  . . . . . . . .
      6  . P P . . P P .
      7  # . 0 . . 1 . #

Each agent moves and perceives as in the grid worlds (:class:`~torchrl_ltl.envs.GridWorld`): the intended
move w.p. 0.9, each perpendicular move w.p. 0.05, a blocked move stays, ``stay`` is exact; it observes its
own cell w.p. 0.9 and each valid 3×3 neighbour with an equal share of 0.1; features are one-hot row ++
one-hot column. What couples the agents is in :mod:`torchrl_ltl.envs._warehouse_rules`: agent 0 moves
first (:func:`resolve_moves`), and boxes re-appear once both agents delivered theirs (:func:`box_step`).
"""

from __future__ import annotations

import functools
from types import MappingProxyType

import torch

from ..automata import LDGBA
from ..errors import MalformedMapError
from ._warehouse_rules import BOX_STATUSES, box_step, resolve_moves
from .gridworld import Cell, GridWorld

__all__ = [
    "BOX_STATUSES",
    "WAREHOUSE_ACTIONS",
    "WAREHOUSE_LEGEND",
    "WAREHOUSE_MAP",
    "WAREHOUSE_EPISODES",
    "WAREHOUSE_MAX_STEPS",
    "WAREHOUSE_TASK",
    "Warehouse",
    "box_step",
    "resolve_moves",
    "warehouse_automaton",
]

#: The 8×8 warehouse of the paper's Section 5c, as this project lays it out (see the module docstring).
WAREHOUSE_MAP = """
a . # # # # . b
a . . . . . . b
. . # P P # . .
. . # P P # . .
. . # # # # . .
. . . . . . . .
. P P . . P P .
# . 0 . . 1 . #
"""

#: The agents' actions, in the paper's order (up, down, right, left, stay), and their (row, column) moves.
WAREHOUSE_ACTIONS: tuple[tuple[str, tuple[int, int]], ...] = (
    ("up", (-1, 0)),
    ("down", (1, 0)),
    ("right", (0, 1)),
    ("left", (0, -1)),
    ("stay", (0, 0)),
)

#: Map characters beyond ``.`` (floor) and ``#`` (wall): packages, pick-up and drop-off spots, start cells.
WAREHOUSE_LEGEND = MappingProxyType(
    {"P": Cell(obstacle=True), "a": Cell("a"), "b": Cell("b"), "0": Cell(), "1": Cell()}
)

#: The team task each agent carries out (the paper's φ = □◇(a ∧ ◇b)).
WAREHOUSE_TASK = "GF(a & F b)"
#: The paper's episode length in the warehouse (joint steps) and its number of training episodes.
WAREHOUSE_MAX_STEPS = 300
WAREHOUSE_EPISODES = 30_000


class Warehouse:
    """The warehouse both agents live in: one agent's grid world, the start cells and the spots' labels.

    The per-agent :attr:`model` is a :class:`~torchrl_ltl.envs.PLPOMDP` of a single agent on the empty
    map: its transitions ignore the other agent and its labels are the spots' own (``a`` on every pick-up
    cell, ``b`` on every drop-off cell, whatever the boxes). :class:`~torchrl_ltl.envs.WarehouseEnv` and
    :class:`~torchrl_ltl.evaluation.JointOracle` add the other agent and the boxes with the same two
    rules, :func:`resolve_moves` and :func:`box_step`.

    Args:
        grid: the map, in the characters of :data:`WAREHOUSE_MAP` (``.`` ``#`` ``P`` ``a`` ``b`` ``0``
            ``1``); exactly one ``0`` and one ``1``, at least one ``a`` and one ``b``.
        move_success: probability of the intended move.
        observe_correct: probability of observing the true cell.

    Raises:
        MalformedMapError: a map :class:`~torchrl_ltl.envs.GridWorld` rejects, or one without exactly one
            start cell per agent or without pick-up or drop-off spots.

    Examples:
        >>> world = Warehouse()
        >>> world.num_states, world.aps, world.action_names
        (42, ('a', 'b'), ('up', 'down', 'right', 'left', 'stay'))
        >>> [world.cells[s] for s in world.starts]
        [(7, 2), (7, 5)]
        >>> print(Warehouse("a . 0\\n. 1 b").render([4, 2]))
        a . 1
        . 0 b
    """

    def __init__(self, grid: str = WAREHOUSE_MAP, *, move_success: float = 0.9, observe_correct: float = 0.9) -> None:
        build = functools.partial(
            GridWorld,
            grid,
            WAREHOUSE_LEGEND,
            move_success=move_success,
            observe_correct=observe_correct,
            aps=("a", "b"),
            actions=WAREHOUSE_ACTIONS,
        )
        parsed = build()
        for symbol, what in (("0", "agent 0's start"), ("1", "agent 1's start")):
            found = parsed.cells_of(symbol)
            if len(found) != 1:
                raise MalformedMapError(
                    f"the warehouse map needs exactly one {symbol!r} ({what} cell), found {len(found)}: {list(found)}."
                )
        for symbol, what in (("a", "pick-up"), ("b", "drop-off")):
            if not parsed.cells_of(symbol):
                raise MalformedMapError(f"the warehouse map has no {symbol!r} ({what}) cell; draw at least one.")
        #: The per-agent grid world; its ``initial`` is agent 0's start (what a single agent would run).
        self.grid = build(start="0")
        self.model = self.grid.model
        self.starts: tuple[int, int] = (
            self.grid.state(self.grid.cells_of("0")[0]),
            self.grid.state(self.grid.cells_of("1")[0]),
        )
        values, _ = self.model.label_distribution()  # static labels: one per cell
        self.cell_labels = values[:, 0].clone()

    @property
    def aps(self) -> tuple[str, ...]:
        """``("a", "b")``: bit 0 of a label is ``a``, bit 1 is ``b``."""
        return self.model.aps

    @property
    def num_states(self) -> int:
        """Cells an agent can stand on."""
        return self.model.num_states

    @property
    def num_actions(self) -> int:
        """Actions per agent (5)."""
        return self.model.num_actions

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.model.action_names

    @property
    def cells(self) -> tuple[tuple[int, int], ...]:
        """``(row, col)`` of each state id."""
        return self.grid.cells

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape

    def state(self, cell: tuple[int, int]) -> int:
        """State id of the cell ``(row, col)``."""
        return self.grid.state(cell)

    def render(self, states: torch.Tensor | list[int] | None = None) -> str:
        """The map as text; with ``states`` (agent 0's and agent 1's cell ids) the agents drawn as ``0``, ``1``."""
        rows = [list(row) for row in self.grid.grid]
        if states is not None:
            for row in rows:
                row[:] = ["." if ch in "01" else ch for ch in row]
            for agent, s in enumerate(torch.as_tensor(states).tolist()):
                r, c = self.cells[s]
                rows[r][c] = str(agent)
        return "\n".join(" ".join(row) for row in rows)

    def __repr__(self) -> str:
        return f"Warehouse({self.shape[0]}×{self.shape[1]}, states={self.num_states})\n{self.render()}"


def warehouse_automaton() -> LDGBA:
    """The LDGBA of :data:`WAREHOUSE_TASK` ``GF(a & F b)`` in the paper's two-state form.

    ``q0`` waits for ``a`` and moves to ``q1``; ``q1`` waits for ``b`` and moves back; both moves are
    accepting (one acceptance set). It is the authors' Task-2 automaton without the trap.
    ``LDGBA.from_ltl(WAREHOUSE_TASK)`` (Spot) gives an equivalent *one*-state automaton with two acceptance
    sets (``GF a & GF b``), under which the paper's reward redesign (reward only when ``q`` changes) never
    pays; use this one with ``reward_mode="redesign"``, or Spot's with ``"frontier"`` (in the warehouse
    both pay every pick-up and every delivery, because ``a`` and ``b`` are perceived only when they count).

    Examples:
        >>> aut = warehouse_automaton()
        >>> aut.aps, aut.num_states, aut.num_sets, aut.sink
        (('a', 'b'), 2, 1, None)
        >>> aut.accepts(prefix=[set()], cycle=[{"a"}, set(), {"b"}])
        True
        >>> aut.accepts(prefix=[{"b"}], cycle=[{"a"}])
        False
    """
    # Labels 0..3 are {}, {a}, {b}, {a, b}.
    return LDGBA(
        ["a", "b"], [[0, 1, 0, 1], [1, 1, 0, 0]], [[0, 1, 0, 1], [0, 0, 1, 1]], num_sets=1, formula=WAREHOUSE_TASK
    )
