"""Grid worlds from an ASCII map and a legend, with the paper's motion and observation noise."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Union

import torch

from ..errors import ConfigError, MalformedMapError, ProbabilityError
from .plpomdp import PLPOMDP, PROBABILITY_TOLERANCE

__all__ = [
    "ACTIONS",
    "Cell",
    "DEFAULT_LEGEND",
    "DYNAMIC_MODELS",
    "GridWorld",
    "MAX_TABLE_BYTES",
    "MOVES",
    "dynamic_events",
]

#: Action names and their (row, column) moves, in the paper's order.
ACTIONS: tuple[tuple[str, tuple[int, int]], ...] = (
    ("up", (-1, 0)),
    ("left", (0, -1)),
    ("down", (1, 0)),
    ("right", (0, 1)),
)

#: The moves an action of :class:`GridWorld` may make: the four neighbours, or ``(0, 0)`` to stay.
MOVES = frozenset({(-1, 0), (1, 0), (0, -1), (0, 1), (0, 0)})

#: The two models of dynamic events: ``swap`` is the paper's text
#: (an event occurs at its own cells w.p. p, and at the other events' cells w.p. 1 - p), ``suppress``
#: the authors' code (the own event w.p. p, no event w.p. 1 - p).
DYNAMIC_MODELS = ("swap", "suppress")
#: Largest dense model :class:`GridWorld` builds by default (transitions ``[S, A, S]`` and observations ``[S, S]``,
#: float64): 4 GiB, a 60 x 60 map uses 0.5 GiB.
MAX_TABLE_BYTES = 4 * 2**30

LabelSpec = Union[str, Sequence[str], Mapping[Any, float]]  # noqa: UP007 (a runtime alias on Python 3.10)


def _label_key(label: Any, symbol: str) -> tuple[str, ...]:
    if isinstance(label, str):
        return (label,) if label else ()
    if isinstance(label, (tuple, list, frozenset, set)) and all(isinstance(p, str) and p for p in label):
        return tuple(sorted(set(label)))
    raise MalformedMapError(
        f"cell {symbol!r}: label {label!r} must be a proposition name, a tuple of names, or () for no event."
    )


@dataclass(frozen=True)
class Cell:
    """What one map character stands for.

    Args:
        labels: the events of the cell: a proposition name (``"a"``), a tuple of names (``("a", "b")``,
            both hold), ``()`` for none, or a distribution ``{label: probability}`` over such labels for a
            dynamic event, e.g. ``{"a": 0.9, (): 0.1}``.
        trap: an absorbing cell: once entered, every action stays there (the paper's trap ``c``).
        obstacle: a blocked cell (``B``): not a state; moves into it stay in place.

    Examples:
        >>> Cell("a").distribution
        ((('a',), 1.0),)
        >>> Cell({"a": 0.9, (): 0.1}).distribution
        ((('a',), 0.9), ((), 0.1))
        >>> Cell("c", trap=True).trap, Cell(obstacle=True).obstacle
        (True, True)
    """

    labels: LabelSpec = ()
    trap: bool = False
    obstacle: bool = False
    distribution: tuple[tuple[tuple[str, ...], float], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        where = f"Cell(labels={self.labels!r})"
        pairs = self.labels.items() if isinstance(self.labels, Mapping) else [(self.labels, 1.0)]
        merged: dict[tuple[str, ...], float] = {}
        for label, p in pairs:
            p = float(p)
            if not p >= 0:
                raise ProbabilityError(f"{where}: label {label!r} has probability {p}; probabilities must be >= 0.")
            key = _label_key(label, where)
            merged[key] = merged.get(key, 0.0) + p
        items = list(merged.items())
        total = sum(merged.values())
        if abs(total - 1) > PROBABILITY_TOLERANCE:
            raise ProbabilityError(f"{where}: label probabilities sum to {total:.7g}, not 1; make them sum to 1.")
        if self.obstacle and (self.trap or any(label for label, _ in items)):
            raise MalformedMapError(f"{where}: an obstacle is not a state, so it can be neither a trap nor labelled.")
        object.__setattr__(self, "distribution", tuple(items))

    @property
    def propositions(self) -> frozenset[str]:
        """Every proposition this cell can emit."""
        return frozenset(p for label, prob in self.distribution if prob > 0 for p in label)


#: Characters every map understands; a legend passed to :class:`GridWorld` extends (or overrides) these.
DEFAULT_LEGEND: Mapping[str, Cell] = MappingProxyType({".": Cell(), "B": Cell(obstacle=True), "#": Cell(obstacle=True)})


def _is_cell(value: object) -> bool:
    """A ``(row, col)`` pair of integers (not booleans)."""
    return (
        isinstance(value, (tuple, list))
        and len(value) == 2
        and all(isinstance(x, int) and not isinstance(x, bool) for x in value)
    )


def dynamic_events(aps: Sequence[str], probability: float = 0.9, model: str = "swap") -> dict[str, Cell]:
    """Legend entries for dynamic events, one per proposition, keyed by the proposition's name.

    Args:
        aps: the events, each drawn on the map with its own name as the character.
        probability: chance that a cell's own event occurs.
        model: ``"swap"`` — otherwise one of the *other* events occurs (shared equally), the paper's
            definition; ``"suppress"`` — otherwise no event occurs, the authors' code.

    Examples:
        >>> dynamic_events(["a", "b"])["a"].distribution
        ((('a',), 0.9), (('b',), 0.1))
        >>> dynamic_events(["a", "b"], model="suppress")["b"].distribution
        ((('b',), 0.9), ((), 0.1))
    """
    if model not in DYNAMIC_MODELS:
        raise ConfigError(f"dynamic model {model!r} is not one of {list(DYNAMIC_MODELS)}.")
    if not 0 <= probability <= 1:
        raise ConfigError(f"event probability {probability!r} must lie in [0, 1].")
    aps = list(aps)
    if model == "swap" and len(aps) < 2:
        raise ConfigError(f"the swap model needs at least two events to swap between, got {aps}; use 'suppress'.")
    legend = {}
    for ap in aps:
        if model == "suppress":
            dist = {ap: probability, (): _rest(probability)}
        else:
            others = [p for p in aps if p != ap]
            dist = {ap: probability, **{p: _rest(probability) / len(others) for p in others}}
        legend[ap] = Cell({k: v for k, v in dist.items() if v > 0})
    return legend


def _rest(p: float) -> float:
    """``1 - p`` without the float noise of the subtraction (so 1 - 0.9 is 0.1, as the paper writes it)."""
    return float(f"{1 - p:.12g}")


def _probability(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 1:
        raise ConfigError(f"{name} must be a probability in [0, 1], got {value!r}.")
    return float(value)


class GridWorld:
    """A grid world built from an ASCII map: the paper's motion and observation noise, labels from a legend.

    Each non-whitespace character of ``grid`` is one cell (rows top to bottom, row 0 first); whitespace
    is ignored, so maps may be indented or spaced. Characters mean what ``legend`` says (on top of
    :data:`DEFAULT_LEGEND`: ``.`` free, ``B`` and ``#`` obstacles). States are the non-obstacle cells in
    row-major order; observations are cells too.

    * Motion, actions :data:`ACTIONS` (up, left, down, right) unless ``actions`` says otherwise: the
      intended move w.p. ``move_success``, each perpendicular move w.p. ``(1 - move_success) / 2``, never
      the opposite; a move off the grid or into an obstacle stays in place; a stay action ``(0, 0)`` is
      exact. Traps are absorbing.
    * Observation: the true cell w.p. ``observe_correct``; the rest shared equally by the 3×3 neighbours
      (diagonals included) inside the grid and not obstacles (all of it on the true cell if none).
      Features: one-hot row ++ one-hot column (``F = rows + cols``).
    * Labels: each cell's :class:`Cell` distribution; ``aps`` are all propositions of the legend, sorted,
      unless given.

    Args:
        grid: the map.
        legend: ``{character: Cell}`` (or ``"free"`` / ``"obstacle"``), extending :data:`DEFAULT_LEGEND`.
        start: initial distribution: ``"free"`` — uniform over cells that are neither trap nor obstacle;
            a legend character — uniform over the cells drawn with it; a cell ``(row, col)``; or a list of
            cells (uniform over them).
        move_success: probability of the intended move.
        observe_correct: probability of observing the true cell.
        rewards: optional ``{character: reward}``: the world's own reward ``R(s, a, s')`` for arriving in
            (or staying in) a cell drawn with that character; other cells give 0.
        aps: proposition order (bit order of labels); may add propositions no cell emits.
        metadata: extra read-only information for ``model.metadata`` (which always has ``"grid"``: this).
        actions: ``(name, (d_row, d_col))`` pairs, one per action in action-id order; each move is one
            of :data:`MOVES`. Default :data:`ACTIONS`.
        max_table_bytes: the largest dense model to allocate (:data:`MAX_TABLE_BYTES`); a bigger map is refused
            before anything is allocated.

    Raises:
        MalformedMapError: unknown character, ragged rows, no cell to stand on, a start or reward naming
            a character the legend or map lacks, an ``aps`` list missing a proposition of the legend, a map whose
            dense tables exceed ``max_table_bytes``.
        ConfigError: a malformed ``actions`` list.

    Examples:
        >>> world = GridWorld('''
        ...     a . B
        ...     . . b
        ... ''', legend={"a": Cell("a"), "b": Cell({"b": 0.9, (): 0.1})}, start="a")
        >>> world.shape, world.cells, world.model.aps
        ((2, 3), ((0, 0), (0, 1), (1, 0), (1, 1), (1, 2)), ('a', 'b'))
        >>> world.model.transitions[world.state((0, 0)), 3].tolist()  # "right" from (0, 0)
        [0.05, 0.9, 0.05, 0.0, 0.0]
        >>> print(world.render(world.state((1, 2))))
        a . B
        . . @
    """

    def __init__(
        self,
        grid: str,
        legend: Mapping[str, Cell | str] | None = None,
        *,
        start: str | tuple[int, int] | Sequence[tuple[int, int]] = "free",
        move_success: float = 0.9,
        observe_correct: float = 0.9,
        rewards: Mapping[str, float] | None = None,
        aps: Sequence[str] | None = None,
        metadata: Mapping[str, Any] | None = None,
        actions: Sequence[tuple[str, tuple[int, int]]] = ACTIONS,
        max_table_bytes: int = MAX_TABLE_BYTES,
    ) -> None:
        self.actions = self._parse_actions(actions)
        self.legend = self._parse_legend(legend)
        self.grid = self._parse_grid(grid)
        self.shape = (len(self.grid), len(self.grid[0]))
        self.move_success = _probability("move_success", move_success)
        self.observe_correct = _probability("observe_correct", observe_correct)
        self.cells = tuple(
            (r, c) for r, row in enumerate(self.grid) for c, ch in enumerate(row) if not self.legend[ch].obstacle
        )
        if not self.cells:
            raise MalformedMapError("the map has no cell an agent can stand on: every cell is an obstacle.")
        self._check_size(max_table_bytes)
        self._state = {cell: s for s, cell in enumerate(self.cells)}
        self.aps = self._resolve_aps(aps)
        self.start = start
        self.model = PLPOMDP(
            self._transitions(),
            self._observations(),
            {s: dict(self._cell(cell).distribution) for s, cell in enumerate(self.cells)},
            self._initial(start),
            self._features(),
            aps=self.aps,
            rewards=self._rewards(rewards),
            action_names=tuple(name for name, _ in self.actions),
            observation_names=tuple(f"({r},{c})" for r, c in self.cells),
            state_names=tuple(f"({r},{c})" for r, c in self.cells),
            metadata={**(metadata or {}), "grid": self},
        )

    # --- parsing -------------------------------------------------------------------------------------
    @staticmethod
    def _parse_actions(actions: Sequence[tuple[str, tuple[int, int]]]) -> tuple[tuple[str, tuple[int, int]], ...]:
        parsed = []
        for item in actions:
            try:
                name, (dr, dc) = item
            except (TypeError, ValueError):
                raise ConfigError(
                    f"action {item!r} must be a pair (name, (d_row, d_col)), e.g. ('stay', (0, 0))."
                ) from None
            if not isinstance(name, str) or not name or (dr, dc) not in MOVES:
                raise ConfigError(
                    f"action {item!r}: the name must be a non-empty string and the move one of {sorted(MOVES)}."
                )
            parsed.append((name, (int(dr), int(dc))))
        names = [name for name, _ in parsed]
        if not parsed or len(set(names)) != len(names):
            raise ConfigError(f"actions {names} must be a non-empty list of distinct names.")
        return tuple(parsed)

    @staticmethod
    def _parse_legend(legend: Mapping[str, Cell | str] | None) -> dict[str, Cell]:
        merged = dict(DEFAULT_LEGEND)
        for symbol, cell in (legend or {}).items():
            if not isinstance(symbol, str) or len(symbol) != 1 or symbol.isspace():
                raise MalformedMapError(f"legend key {symbol!r} must be a single non-whitespace character.")
            if cell == "free":
                cell = Cell()
            elif cell == "obstacle":
                cell = Cell(obstacle=True)
            elif not isinstance(cell, Cell):
                raise MalformedMapError(
                    f"legend[{symbol!r}] = {cell!r}: use 'free', 'obstacle' or a Cell, e.g. Cell('a') for a "
                    f"cell labelled a, Cell('c', trap=True) for a trap."
                )
            merged[symbol] = cell
        return merged

    def _parse_grid(self, grid: str) -> list[str]:
        if not isinstance(grid, str):
            raise MalformedMapError(f"the map must be a string, one line per row, got {type(grid).__name__}.")
        rows = ["".join(line.split()) for line in grid.splitlines()]
        rows = [row for row in rows if row]
        if not rows:
            raise MalformedMapError("the map is empty: give at least one row of cells.")
        for r, row in enumerate(rows):
            if len(row) != len(rows[0]):
                raise MalformedMapError(
                    f"ragged map: row {r} ({row!r}) has {len(row)} cells but row 0 ({rows[0]!r}) has "
                    f"{len(rows[0])}; every row must have the same number of cells."
                )
            for c, ch in enumerate(row):
                if ch not in self.legend:
                    raise MalformedMapError(
                        f"unknown character {ch!r} at row {r}, column {c}; the legend knows "
                        f"{sorted(self.legend)}. Add it, e.g. legend={{{ch!r}: Cell({ch!r})}}."
                    )
        return rows

    def _resolve_aps(self, aps: Sequence[str] | None) -> tuple[str, ...]:
        used = set().union(*(self.legend[ch].propositions for row in self.grid for ch in row))
        declared = set().union(*(cell.propositions for cell in self.legend.values()))
        if aps is None:
            return tuple(sorted(declared))
        missing = sorted(used - set(aps))
        if missing:
            raise MalformedMapError(
                f"aps {list(aps)} leaves out {missing}, which cells of the map emit; add them to aps."
            )
        return tuple(aps)

    # --- queries -------------------------------------------------------------------------------------
    def _cell(self, cell: tuple[int, int]) -> Cell:
        return self.legend[self.symbol(cell)]

    def symbol(self, cell: tuple[int, int]) -> str:
        """The map character at ``(row, col)``."""
        r, c = cell
        return self.grid[r][c]

    def state(self, cell: tuple[int, int]) -> int:
        """The state id of the non-obstacle cell ``(row, col)``."""
        try:
            return self._state[tuple(cell)]
        except (KeyError, TypeError):
            raise MalformedMapError(
                f"{cell!r} is not a cell an agent can stand on in this {self.shape[0]}×{self.shape[1]} map "
                f"(outside the grid or an obstacle)."
            ) from None

    def cells_of(self, symbol: str) -> tuple[tuple[int, int], ...]:
        """The cells drawn with ``symbol``, row-major."""
        return tuple(cell for cell in self.cells if self.symbol(cell) == symbol)

    def render(self, state: int | None = None, marker: str = "@") -> str:
        """The map as text, with ``marker`` on the cell of ``state``; one space between cells."""
        rows = [list(row) for row in self.grid]
        if state is not None:
            r, c = self.cells[int(state)]
            rows[r][c] = marker
        return "\n".join(" ".join(row) for row in rows)

    # --- tables --------------------------------------------------------------------------------------
    def _check_size(self, limit: int) -> None:
        # The model's tables are dense: transitions [S, A, S] and observations [S, S] in float64.
        states = len(self.cells)
        needed = 8 * states * states * (len(self.actions) + 1)
        if needed > limit:
            raise MalformedMapError(
                f"a {self.shape[0]}x{self.shape[1]} map ({states:,} free cells) needs {needed / 2**30:,.1f} GiB for "
                f"its dense transition and observation tables, above max_table_bytes={limit:,} "
                f"({limit / 2**30:.1f} GiB); use a smaller map, or raise max_table_bytes if the machine has the memory."
            )

    def _free(self, r: int, c: int) -> bool:
        return 0 <= r < self.shape[0] and 0 <= c < self.shape[1] and not self.legend[self.grid[r][c]].obstacle

    def _transitions(self) -> torch.Tensor:
        num = len(self.cells)
        table = torch.zeros(num, len(self.actions), num, dtype=torch.float64)
        side = _rest(self.move_success) / 2
        for s, (r, c) in enumerate(self.cells):
            if self._cell((r, c)).trap:
                table[s, :, s] = 1.0
                continue
            for a, (_, (dr, dc)) in enumerate(self.actions):
                # Perpendicular moves of (dr, dc) are (dc, dr) and (-dc, -dr); those of a stay are stays.
                for (mr, mc), p in (((dr, dc), self.move_success), ((dc, dr), side), ((-dc, -dr), side)):
                    target = (r + mr, c + mc) if self._free(r + mr, c + mc) else (r, c)
                    table[s, a, self._state[target]] += p
        return table

    def _observations(self) -> torch.Tensor:
        num = len(self.cells)
        table = torch.zeros(num, num, dtype=torch.float64)
        for s, (r, c) in enumerate(self.cells):
            neighbours = [
                self._state[(r + dr, c + dc)]
                for dr in (-1, 0, 1)
                for dc in (-1, 0, 1)
                if (dr, dc) != (0, 0) and self._free(r + dr, c + dc)
            ]
            if neighbours:
                table[s, s] = self.observe_correct
                table[s, neighbours] = _rest(self.observe_correct) / len(neighbours)
            else:
                table[s, s] = 1.0
        return table

    def _features(self) -> torch.Tensor:
        rows, cols = self.shape
        features = torch.zeros(len(self.cells), rows + cols)
        for o, (r, c) in enumerate(self.cells):
            features[o, r] = 1.0
            features[o, rows + c] = 1.0
        return features

    def _initial(self, start: str | tuple[int, int] | Sequence[tuple[int, int]]) -> torch.Tensor:
        if start == "free":
            cells = [cell for cell in self.cells if not self._cell(cell).trap]
            if not cells:
                raise MalformedMapError("start='free' but every cell an agent can stand on is a trap.")
        elif isinstance(start, str):
            if start not in self.legend:
                raise MalformedMapError(
                    f"start={start!r} is neither 'free' nor a legend character {sorted(self.legend)}."
                )
            cells = list(self.cells_of(start))
            if not cells:
                raise MalformedMapError(f"start={start!r}: the legend has {start!r} but the map never uses it.")
        elif _is_cell(start):
            cells = [tuple(start)]
        else:
            cells = [tuple(cell) for cell in start] if all(_is_cell(cell) for cell in start) else None
            if not cells:
                raise MalformedMapError(
                    f"start={start!r} must be 'free', a legend character, a cell (row, col) of integers or a "
                    "non-empty list of cells."
                )
        initial = torch.zeros(len(self.cells), dtype=torch.float64)
        initial[[self.state(cell) for cell in cells]] = 1.0 / len(cells)
        return initial / initial.sum()

    def _rewards(self, rewards: Mapping[str, float] | None) -> torch.Tensor | None:
        if rewards is None:
            return None
        per_state = torch.zeros(len(self.cells), dtype=torch.float64)
        used = {ch for row in self.grid for ch in row}
        for symbol, value in rewards.items():
            if symbol not in used:
                raise MalformedMapError(
                    f"rewards names {symbol!r}, which the map does not use (its characters: {sorted(used)})."
                )
            for cell in self.cells_of(symbol):
                per_state[self.state(cell)] = float(value)
        return per_state

    def __repr__(self) -> str:
        return f"GridWorld({self.shape[0]}×{self.shape[1]}, states={len(self.cells)}, aps={self.aps})\n{self.render()}"
