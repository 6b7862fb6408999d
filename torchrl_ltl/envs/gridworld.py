"""Grid worlds from an ASCII map and a legend, with the paper's motion and observation noise."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Any, Union

import numpy as np
import torch

from ..errors import ConfigError, MalformedMapError, ProbabilityError
from ._sparse import LazyNames, SparseTable
from .plpomdp import PLPOMDP, PROBABILITY_TOLERANCE

__all__ = [
    "ACTIONS",
    "Cell",
    "DEFAULT_LEGEND",
    "DYNAMIC_MODELS",
    "FEATURE_KINDS",
    "GridWorld",
    "MAX_AUTO_DENSE_BYTES",
    "MAX_TABLE_BYTES",
    "MOVES",
    "TABLE_KINDS",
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
#: Largest dense table :class:`GridWorld` allocates (transitions ``[S, A, S]`` and observations ``[S, S]`` in
#: float64 with ``tables="dense"``, one-hot features ``[S, rows + cols]`` in float32): 4 GiB; a bigger one
#: is refused before anything is allocated.
MAX_TABLE_BYTES = 4 * 2**30
#: Largest dense model ``tables="auto"`` builds (256 MiB: about 2,500 cells with 4 actions, a 50 x 50 map); a
#: larger map gets sparse tables and, with ``features="auto"``, coordinate features.
MAX_AUTO_DENSE_BYTES = 2**28
#: ``tables=``: ``"dense"`` tensors, :class:`~torchrl_ltl.envs.SparseTable` s, or ``"auto"`` by size.
TABLE_KINDS = ("auto", "dense", "sparse")
#: ``features=``: ``"onehot"`` row ++ column (``F = rows + cols``), ``"coordinates"`` ``(row, col)`` scaled
#: to ``[0, 1]`` (``F = 2``), or ``"auto"``: one-hot on maps small enough for dense tables, else coordinates.
FEATURE_KINDS = ("auto", "onehot", "coordinates")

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


class _CellNames(LazyNames):
    """``"(r,c)"`` of each state of a large map, made on demand."""

    def __init__(self, positions: torch.Tensor, cols: int) -> None:
        self.positions, self.cols = positions, cols

    def __len__(self) -> int:
        return len(self.positions)

    def name(self, i: int) -> str:
        r, c = divmod(int(self.positions[i]), self.cols)
        return f"({r},{c})"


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
    * Features (:data:`FEATURE_KINDS`): one-hot row ++ one-hot column (``F = rows + cols``), or the
      cell's ``(row, col)`` scaled to ``[0, 1]`` (``F = 2``) on large maps.
    * Labels: each cell's :class:`Cell` distribution; ``aps`` are all propositions of the legend, sorted,
      unless given.

    The tables are built with tensor ops over the whole grid (no loop per cell). Maps whose dense tables
    fit :data:`MAX_AUTO_DENSE_BYTES` get dense tensors, larger ones :class:`~torchrl_ltl.envs.SparseTable`
    s (``tables``): a 1000 × 1000 map builds in seconds (``benchmarks/large_grid.py``). Both give the
    same sampler tables and episodes for the same map.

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
        max_table_bytes: the largest dense table to allocate (:data:`MAX_TABLE_BYTES`): dense transition and
            observation tables, one-hot features; a bigger map is refused before anything is allocated.
        tables: ``"auto"`` (dense up to :data:`MAX_AUTO_DENSE_BYTES`, else sparse), ``"dense"`` or ``"sparse"``.
        features: ``"auto"`` (one-hot where ``tables="auto"`` would be dense, else coordinates),
            ``"onehot"`` or ``"coordinates"``.

    Raises:
        MalformedMapError: unknown character, ragged rows, no cell to stand on, a start or reward naming
            a character the legend or map lacks, an ``aps`` list missing a proposition of the legend, a map whose
            dense tables or one-hot features exceed ``max_table_bytes``.
        ConfigError: a malformed ``actions`` list, an unknown ``tables`` or ``features`` kind.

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

        A large map gets sparse tables and coordinate features:

        >>> large = GridWorld("a" + "." * 299 + "\\n" + ("." * 300 + "\\n") * 299, {"a": Cell("a")})
        >>> large.model.is_sparse, large.model.num_states, large.model.num_features, large.tables
        (True, 90000, 2, 'sparse')
        >>> large.model.sparse_transitions().width, large.cells[301]
        (3, (1, 1))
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
        tables: str = "auto",
        features: str = "auto",
    ) -> None:
        self.actions = self._parse_actions(actions)
        self.legend = self._parse_legend(legend)
        self.grid = self._parse_grid(grid)
        self.shape = (len(self.grid), len(self.grid[0]))
        self.move_success = _probability("move_success", move_success)
        self.observe_correct = _probability("observe_correct", observe_correct)
        self._index_cells()
        self.tables, self.features = self._resolve_kinds(tables, features, max_table_bytes)
        self.aps = self._resolve_aps(aps)
        self.start = start
        sparse = self.tables == "sparse"
        self._neighbours: dict[tuple[int, int], tuple[torch.Tensor, torch.Tensor]] = {}
        transitions, observations = self._transitions(), self._observations()
        del self._neighbours
        if not sparse:
            transitions, observations = transitions.to_dense(), observations.to_dense()
        if sparse:
            names = _CellNames(self._positions, self.shape[1])
        else:
            names = tuple(f"({r},{c})" for r, c in self.cells)
        self.model = PLPOMDP(
            transitions,
            observations,
            self._labels(),
            self._initial(start),
            self._features(),
            aps=self.aps,
            rewards=self._rewards(rewards),
            action_names=tuple(name for name, _ in self.actions),
            observation_names=names,
            state_names=names,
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
        """The rows, checked; also sets ``_codes``: long ``[rows, cols]``, each cell's index in ``_symbols``."""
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
        # One code point per cell, looked up in the sorted legend characters all at once.
        self._symbols = tuple(sorted(self.legend))
        points = np.frombuffer("".join(rows).encode("utf-32-le"), dtype=np.uint32)
        known = np.array([ord(ch) for ch in self._symbols], dtype=np.uint32)
        codes = np.searchsorted(known, points).clip(max=len(known) - 1)
        unknown = known[codes] != points
        if unknown.any():
            r, c = divmod(int(unknown.argmax()), len(rows[0]))
            ch = rows[r][c]
            raise MalformedMapError(
                f"unknown character {ch!r} at row {r}, column {c}; the legend knows "
                f"{sorted(self.legend)}. Add it, e.g. legend={{{ch!r}: Cell({ch!r})}}."
            )
        self._codes = torch.from_numpy(codes.astype(np.int64)).reshape(len(rows), len(rows[0]))
        return rows

    def _index_cells(self) -> None:
        """The free cells: flat positions ``[S]`` (row-major), and the state id of each position (``-1``: obstacle)."""
        obstacle = torch.tensor([self.legend[ch].obstacle for ch in self._symbols])
        trap = torch.tensor([self.legend[ch].trap for ch in self._symbols])
        flat = self._codes.reshape(-1)
        self._free = ~obstacle[flat]
        self._positions = self._free.nonzero().squeeze(-1)
        if not len(self._positions):
            raise MalformedMapError("the map has no cell an agent can stand on: every cell is an obstacle.")
        self._state_ids = torch.full((flat.numel(),), -1, dtype=torch.long)
        self._state_ids[self._positions] = torch.arange(len(self._positions))
        self._state_codes = flat[self._positions]  # [S]: each state's index in _symbols
        self._trap = trap[self._state_codes]

    def _resolve_kinds(self, tables: str, features: str, limit: int) -> tuple[str, str]:
        if tables not in TABLE_KINDS:
            raise ConfigError(f"tables={tables!r} is not one of {list(TABLE_KINDS)}.")
        if features not in FEATURE_KINDS:
            raise ConfigError(f"features={features!r} is not one of {list(FEATURE_KINDS)}.")
        states, (rows, cols) = len(self._positions), self.shape
        dense_bytes = 8 * states * states * (len(self.actions) + 1)
        large = dense_bytes > MAX_AUTO_DENSE_BYTES
        tables = ("sparse" if large else "dense") if tables == "auto" else tables
        features = ("coordinates" if large else "onehot") if features == "auto" else features
        if tables == "dense" and dense_bytes > limit:
            raise MalformedMapError(
                f"a {rows}x{cols} map ({states:,} free cells) needs {dense_bytes / 2**30:,.1f} GiB for "
                f"its dense transition and observation tables, above max_table_bytes={limit:,} "
                f"({limit / 2**30:.1f} GiB); use tables='sparse' (or 'auto'), a smaller map, or raise "
                f"max_table_bytes if the machine has the memory."
            )
        onehot_bytes = 4 * states * (rows + cols)
        if features == "onehot" and onehot_bytes > limit:
            raise MalformedMapError(
                f"one-hot features of a {rows}x{cols} map ({states:,} free cells, F = {rows + cols:,}) need "
                f"{onehot_bytes / 2**30:,.1f} GiB, above max_table_bytes={limit:,} ({limit / 2**30:.1f} GiB), "
                f"and every step would emit {rows + cols:,} floats per env; use features='coordinates' (or 'auto')."
            )
        return tables, features

    def _resolve_aps(self, aps: Sequence[str] | None) -> tuple[str, ...]:
        used_codes = torch.unique(self._codes).tolist()
        used = set().union(*(self.legend[self._symbols[i]].propositions for i in used_codes))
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
    @cached_property
    def cells(self) -> tuple[tuple[int, int], ...]:
        """``(row, col)`` of each state id (made on first use on large maps)."""
        rows, cols = (self._positions // self.shape[1]).tolist(), (self._positions % self.shape[1]).tolist()
        return tuple(zip(rows, cols, strict=True))

    def _cell(self, cell: tuple[int, int]) -> Cell:
        return self.legend[self.symbol(cell)]

    def symbol(self, cell: tuple[int, int]) -> str:
        """The map character at ``(row, col)``."""
        r, c = cell
        return self.grid[r][c]

    def state(self, cell: tuple[int, int]) -> int:
        """The state id of the non-obstacle cell ``(row, col)``."""
        rows, cols = self.shape
        if _is_cell(cell) and 0 <= cell[0] < rows and 0 <= cell[1] < cols:
            state = int(self._state_ids[cell[0] * cols + cell[1]])
            if state >= 0:
                return state
        raise MalformedMapError(
            f"{cell!r} is not a cell an agent can stand on in this {rows}×{cols} map (outside the grid or an obstacle)."
        )

    def _states_of(self, symbol: str) -> torch.Tensor:
        """long ``[n]``: the states drawn with ``symbol``, in order."""
        if symbol not in self.legend:
            return torch.zeros(0, dtype=torch.long)
        return (self._state_codes == self._symbols.index(symbol)).nonzero().squeeze(-1)

    def cells_of(self, symbol: str) -> tuple[tuple[int, int], ...]:
        """The cells drawn with ``symbol``, row-major."""
        positions = self._positions[self._states_of(symbol)]
        cols = self.shape[1]
        return tuple(zip((positions // cols).tolist(), (positions % cols).tolist(), strict=True))

    def render(self, state: int | None = None, marker: str = "@") -> str:
        """The map as text, with ``marker`` on the cell of ``state``; one space between cells."""
        rows = [list(row) for row in self.grid]
        if state is not None:
            r, c = divmod(int(self._positions[int(state)]), self.shape[1])
            rows[r][c] = marker
        return "\n".join(" ".join(row) for row in rows)

    # --- tables --------------------------------------------------------------------------------------
    def _neighbour(self, dr: int, dc: int) -> tuple[torch.Tensor, torch.Tensor]:
        """For every state: the state one ``(dr, dc)`` away, and whether that cell is free (inside, no obstacle).

        Kept while the tables are built (motion and observation ask for the same few offsets many times).
        """
        key = (dr, dc)
        if key not in self._neighbours:
            self._neighbours[key] = self._neighbour_of(dr, dc)
        return self._neighbours[key]

    def _neighbour_of(self, dr: int, dc: int) -> tuple[torch.Tensor, torch.Tensor]:
        (rows, cols), positions = self.shape, self._positions
        r, c = positions // cols + dr, positions % cols + dc
        inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
        target = (r.clamp(0, rows - 1) * cols + c.clamp(0, cols - 1)) if (dr, dc) != (0, 0) else positions
        ok = inside & self._free[target]
        return torch.where(ok, self._state_ids[target], -1), ok

    def _transitions(self) -> SparseTable:
        states = torch.arange(len(self._positions))
        side = _rest(self.move_success) / 2
        index, probs = [], []
        for _, (dr, dc) in self.actions:
            # Perpendicular moves of (dr, dc) are (dc, dr) and (-dc, -dr); those of a stay are stays.
            for (mr, mc), p in (((dr, dc), self.move_success), ((dc, dr), side), ((-dc, -dr), side)):
                target, ok = self._neighbour(mr, mc)
                index.append(torch.where(ok, target, states))
                probs.append(torch.full((len(states),), p, dtype=torch.float64))
        index = torch.stack(index, -1).reshape(len(states), len(self.actions), 3)
        probs = torch.stack(probs, -1).reshape(len(states), len(self.actions), 3)
        # Traps are absorbing: every action stays w.p. exactly 1.
        index[self._trap] = states[self._trap, None, None]
        probs[self._trap] = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
        return SparseTable(index, probs, len(states))

    def _observations(self) -> SparseTable:
        states = torch.arange(len(self._positions))
        offsets = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0)]
        targets, ok = zip(*(self._neighbour(dr, dc) for dr, dc in offsets), strict=True)
        ok = torch.stack(ok, -1)
        count = ok.sum(-1, keepdim=True)
        # Tensor / tensor: a scalar numerator would be applied as a reciprocal product, off by an ulp.
        divisor = count.clamp(min=1).double()
        share = torch.where(ok, torch.full_like(divisor, _rest(self.observe_correct)) / divisor, 0.0)
        own = torch.full(count.shape, self.observe_correct, dtype=torch.float64).masked_fill_(count == 0, 1.0)
        index = torch.cat([states[:, None], torch.where(ok, torch.stack(targets, -1), 0)], -1)
        return SparseTable(index, torch.cat([own, share], -1), len(states))

    def _labels(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(values [S, K], probs [S, K])``: each state's label distribution, from its character's :class:`Cell`."""
        bit = {p: 1 << i for i, p in enumerate(self.aps)}
        width = max(len(self.legend[ch].distribution) for ch in self._symbols)
        values = torch.zeros(len(self._symbols), width, dtype=torch.long)
        probs = torch.zeros(len(self._symbols), width, dtype=torch.float64)
        for i, ch in enumerate(self._symbols):
            for k, (label, p) in enumerate(self.legend[ch].distribution):
                values[i, k] = sum(bit[name] for name in label) if all(name in bit for name in label) else -1
                probs[i, k] = p
        used = torch.zeros(len(self._symbols), dtype=torch.bool)
        used[torch.unique(self._state_codes)] = True
        if ((values < 0) & (probs > 0) & used[:, None]).any():
            raise MalformedMapError(f"the legend emits propositions outside aps {list(self.aps)}.")
        values = values.clamp(min=0)
        return values[self._state_codes], probs[self._state_codes]

    def _features(self) -> torch.Tensor:
        (rows, cols), positions = self.shape, self._positions
        r, c = positions // cols, positions % cols
        if self.features == "coordinates":
            return torch.stack([r / max(rows - 1, 1), c / max(cols - 1, 1)], -1).to(torch.float32)
        features = torch.zeros(len(positions), rows + cols)
        states = torch.arange(len(positions))
        features[states, r] = 1.0
        features[states, rows + c] = 1.0
        return features

    def _initial(self, start: str | tuple[int, int] | Sequence[tuple[int, int]]) -> torch.Tensor:
        if isinstance(start, str) and start == "free":
            states = (~self._trap).nonzero().squeeze(-1)
            if not len(states):
                raise MalformedMapError("start='free' but every cell an agent can stand on is a trap.")
        elif isinstance(start, str):
            if start not in self.legend:
                raise MalformedMapError(
                    f"start={start!r} is neither 'free' nor a legend character {sorted(self.legend)}."
                )
            states = self._states_of(start)
            if not len(states):
                raise MalformedMapError(f"start={start!r}: the legend has {start!r} but the map never uses it.")
        elif _is_cell(start):
            states = torch.tensor([self.state(tuple(start))])
        else:
            cells = [tuple(cell) for cell in start] if all(_is_cell(cell) for cell in start) else None
            if not cells:
                raise MalformedMapError(
                    f"start={start!r} must be 'free', a legend character, a cell (row, col) of integers or a "
                    "non-empty list of cells."
                )
            states = torch.tensor([self.state(cell) for cell in cells])
        initial = torch.zeros(len(self._positions), dtype=torch.float64)
        initial[states] = 1.0 / len(states)
        return initial / initial.sum()

    def _rewards(self, rewards: Mapping[str, float] | None) -> torch.Tensor | None:
        if rewards is None:
            return None
        per_state = torch.zeros(len(self._positions), dtype=torch.float64)
        used = {self._symbols[i] for i in torch.unique(self._codes).tolist()}
        for symbol, value in rewards.items():
            if symbol not in used:
                raise MalformedMapError(
                    f"rewards names {symbol!r}, which the map does not use (its characters: {sorted(used)})."
                )
            per_state[self._states_of(symbol)] = float(value)
        return per_state

    def __repr__(self) -> str:
        size = f"{self.shape[0]}×{self.shape[1]}, states={len(self._positions)}"
        return f"GridWorld({size}, aps={self.aps})\n{self.render()}"
