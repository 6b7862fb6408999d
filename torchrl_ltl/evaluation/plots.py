"""Figures of training runs: the paper-style reward curve and an agent's path on a grid world.

Matplotlib's object-oriented API is used (``matplotlib.figure.Figure``), so nothing here touches pyplot's
global state or needs a display; save with ``fig.savefig(path)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..errors import ConfigError

__all__ = ["GridPath", "paper_curve", "paper_score", "plot_grid_path", "plot_reward_curves", "record_path"]


def _positive(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{name} must be an integer >= 1, got {value!r}.")
    return value


def paper_curve(returns: Sequence[float], *, block: int = 10, sma: int = 50) -> tuple[np.ndarray, ...]:
    """The paper's training curve: means of consecutive blocks of ``block`` episodes and their SMA.

    Args:
        returns: accumulated reward of each training episode, in the order the episodes ended.
        block: episodes per point (10 in the paper); an incomplete last block is dropped.
        sma: window of the simple moving average over the points (50 in the paper).

    Returns:
        ``(episodes, points, smooth)``: the episode count at the end of each block, the block means, and
        the SMA of the points (``nan`` for the first ``sma - 1`` points, where the window is not full).

    Examples:
        >>> episodes, points, smooth = paper_curve(list(range(40)), block=10, sma=2)
        >>> episodes.tolist(), points.tolist(), smooth.tolist()
        ([10, 20, 30, 40], [4.5, 14.5, 24.5, 34.5], [nan, 9.5, 19.5, 29.5])
    """
    block, sma = _positive("block", block), _positive("sma", sma)
    values = np.asarray(returns, dtype=np.float64)
    count = len(values) // block
    points = values[: count * block].reshape(count, block).mean(1)
    smooth = np.full(count, np.nan)
    if count >= sma:
        smooth[sma - 1 :] = np.convolve(points, np.ones(sma) / sma, mode="valid")
    return (np.arange(1, count + 1) * block, points, smooth)


def paper_score(returns: Sequence[float], *, block: int = 10, last: int = 100) -> float:
    """How the paper's numbers were read off its curves: the mean of the last ``last`` block means.

    ``nan`` when there is not a single complete block.

    Examples:
        >>> paper_score([1.0] * 10 + [3.0] * 10, block=10, last=1)
        3.0
    """
    _, points, _ = paper_curve(returns, block=block, sma=1)
    return float(points[-_positive("last", last) :].mean()) if len(points) else float("nan")


def plot_reward_curves(
    curves: Mapping[str, Sequence[float]] | Sequence[float],
    *,
    block: int = 10,
    sma: int = 50,
    oracle: float | None = None,
    paper: Mapping[str, float] | float | None = None,
    title: str | None = None,
    ylabel: str = "accumulated reward per episode",
) -> Figure:
    """Training reward curves in the paper's style: block means (faint) and their SMA (solid).

    Args:
        curves: per-episode returns, or ``{label: returns}`` for several runs on one axes.
        block, sma: see :func:`paper_curve`.
        oracle: the fully observable optimum per episode, drawn as a dashed line.
        paper: the paper's reported number(s), drawn as dotted lines (one per label if a mapping).
        title: axes title.
        ylabel: y-axis label.

    Examples:
        >>> fig = plot_reward_curves({"LSTM": [1.0] * 600, "MLP": [0.5] * 600}, oracle=1.2, paper={"LSTM": 0.9})
        >>> [line.get_label() for line in fig.axes[0].get_lines()][:2]
        ['LSTM', '_child1']
    """
    if not isinstance(curves, Mapping):
        curves = {"training": curves}
    fig = Figure(figsize=(7, 4), constrained_layout=True)
    ax = fig.add_subplot()
    colours = {}
    for i, (label, returns) in enumerate(curves.items()):
        episodes, points, smooth = paper_curve(returns, block=block, sma=sma)
        colour = f"C{i}"
        colours[label] = colour
        ax.plot(episodes, smooth, color=colour, lw=2, label=label)
        ax.plot(episodes, points, color=colour, lw=0.6, alpha=0.3)
    # What the two line styles are, once for all curves: the legend says it, not only the caption.
    ax.plot([], [], color="grey", lw=2, label=f"solid: moving average of {sma} points")
    ax.plot(
        [],
        [],
        color="grey",
        lw=0.6,
        alpha=0.5,
        label=f"faint: {block}-episode means" if block > 1 else "faint: episodes",
    )
    if oracle is not None:
        ax.axhline(oracle, color="k", ls="--", lw=1, label=f"oracle (fully observable) {oracle:,.0f}")
    papers = paper if isinstance(paper, Mapping) else ({} if paper is None else {"paper": paper})
    for label, value in papers.items():
        name = label if label.startswith("paper") else f"paper, {label}"
        ax.axhline(value, color=colours.get(label, "grey"), ls=":", lw=1.2, label=f"{name} {value:,.0f}")
    ax.set_xlabel("training episodes")
    ax.set_ylabel(ylabel)
    ax.set_title(title or f"{block}-episode averages (faint) and their SMA-{sma} (solid)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


@dataclass(frozen=True)
class GridPath:
    """One greedy episode: world states, automaton states and what it earned.

    Attributes:
        states: world state ids, ``T + 1`` of them (the reset state first).
        q: automaton state after each of them.
        visited: the frontier's visited-sets bitmask after each of them (``None`` without frontier).
        epsilon: per step, whether it was an ε-jump (the world held).
        reward: accumulated reward of the episode.
    """

    states: list[int]
    q: list[int]
    visited: list[int] | None
    epsilon: list[bool]
    reward: float


def record_path(env: EnvBase, policy: TensorDictModuleBase, *, steps: int, seed: int = 0) -> GridPath:
    """One greedy episode of ``policy`` on the first row of a product env, for :func:`plot_grid_path`.

    Runs ``steps`` env steps (ε-jumps included) or until the episode ends, under
    ``ExplorationType.DETERMINISTIC`` and ``torch.no_grad()``; the env is seeded with ``seed`` and torch's
    global generator is forked, so the caller's random state is kept.

    Examples:
        >>> from torchrl_ltl.automata import LDGBA
        >>> from torchrl_ltl.envs import paper_gridworld
        >>> from torchrl_ltl.evaluation import Oracle
        >>> from torchrl_ltl.envs import make_product_env
        >>> model, gf_b = paper_gridworld("goal"), LDGBA(["a", "b"], [[0] * 4], [[0, 0, 1, 1]])
        >>> env = make_product_env(model, gf_b, num_envs=1, seed=0)
        >>> path = record_path(env, Oracle(model, gf_b, gamma=0.98).policy(), steps=30)
        >>> len(path.states), path.reward > 0
        (31, True)
    """
    steps = _positive("steps", steps)
    with torch.random.fork_rng(devices=[]), set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        torch.manual_seed(seed)
        env.set_seed(seed)
        rollout = env.rollout(steps, policy, break_when_any_done=True)[0]
    states = [int(rollout[0]["state"])] + rollout["next", "state"].tolist()
    q = [int(rollout[0]["q"])] + rollout["next", "q"].tolist()
    visited = None
    if "visited" in rollout.keys():
        visited = [int(rollout[0]["visited"])] + rollout["next", "visited"].tolist()
    epsilon = rollout["next", "epsilon_step"].reshape(-1).tolist()
    return GridPath(states, q, visited, epsilon, float(rollout["next", "reward"].sum()))


_CELL_COLOURS = {"free": "#ffffff", "obstacle": "#4d4d4d", "trap": "#f4a6a6", "labelled": "#cfe3f7"}


def plot_grid_path(grid, path: GridPath, *, title: str | None = None, jitter: float = 0.22, seed: int = 0) -> Figure:
    """An agent's path on a grid world, each move coloured by the automaton state it was taken in.

    Moves are drawn between cell centres, shifted by a small random offset per step so that repeated
    passes through a cell stay visible; the start is a star, the end a cross; ε-jumps draw nothing. The
    colour of the move from ``states[t]`` is the automaton state ``q[t]`` (with the frontier's
    visited acceptance sets when the path has them: the frontier automaton of ``GF(a & F b)`` has a single
    state, its progress is in ``visited``). The legend names the colours and the start and end markers.

    Args:
        grid: a :class:`~torchrl_ltl.envs.GridWorld` (``model.metadata["grid"]`` of the paper's worlds).
        path: from :func:`record_path`.
        title: axes title (default: the episode's reward).
        jitter: largest offset of a move from the cell centres, in cells.
        seed: seed of the offsets.

    Examples:
        >>> from torchrl_ltl.envs import paper_gridworld
        >>> grid = paper_gridworld("task").metadata["grid"]
        >>> path = GridPath(states=[0, 1, 2], q=[0, 1, 1], visited=None, epsilon=[False, False], reward=10.0)
        >>> fig = plot_grid_path(grid, path)
        >>> [text.get_text() for text in fig.axes[0].get_legend().get_texts()]
        ['q0', 'q1', 'start', 'end']
    """
    rows, cols = grid.shape
    fig = Figure(figsize=(5.5, 5.5), constrained_layout=True)
    ax = fig.add_subplot()
    kinds = list(_CELL_COLOURS)
    image = np.zeros((rows, cols), dtype=int)
    for r in range(rows):
        for c in range(cols):
            symbol = grid.symbol((r, c))
            cell = grid.legend[symbol]
            kind = "obstacle" if cell.obstacle else "trap" if cell.trap else "labelled" if cell.propositions else "free"
            image[r, c] = kinds.index(kind)
            if kind in ("labelled", "trap"):
                ax.text(c, r, symbol, ha="center", va="center", fontsize=11, color="#555555")
    ax.imshow(image, cmap=ListedColormap(list(_CELL_COLOURS.values())), vmin=0, vmax=len(kinds) - 1)
    ax.set_xticks(np.arange(-0.5, cols, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, rows, 1), minor=True)
    ax.grid(which="minor", color="#bbbbbb", lw=0.5)
    ax.tick_params(which="minor", length=0)
    ax.set_xticks(range(cols))
    ax.set_yticks(range(rows))

    cells = np.array([grid.cells[s] for s in path.states], dtype=float)  # (row, col)
    offsets = np.random.default_rng(seed).uniform(-jitter, jitter, size=cells.shape)
    points = cells + offsets
    keys = list(zip(path.q, path.visited or [None] * len(path.q), strict=True))
    names = {key: f"q{key[0]}" if key[1] is None else f"q{key[0]}, {_sets(key[1])}" for key in keys}
    order = sorted(set(keys), key=lambda k: (k[0], -1 if k[1] is None else k[1]))
    handles = {}
    for t in range(len(path.states) - 1):
        if t < len(path.epsilon) and path.epsilon[t]:
            continue  # an ε-jump: the world did not move
        colour = f"C{order.index(keys[t]) % 10}"
        (line,) = ax.plot(points[t : t + 2, 1], points[t : t + 2, 0], color=colour, lw=1.2, alpha=0.8)
        handles.setdefault(keys[t], line)
    (start,) = ax.plot(points[0, 1], points[0, 0], marker="*", ms=14, color="k", ls="none")
    (end,) = ax.plot(points[-1, 1], points[-1, 0], marker="x", ms=10, mew=2, color="k", ls="none")
    shown = [key for key in order if key in handles]
    heading = (
        "automaton state" if all(k[1] is None for k in shown) else "automaton state and the\nacceptance sets visited"
    )
    ax.legend([*(handles[k] for k in shown), start, end], [*(names[k] for k in shown), "start", "end"], fontsize=8,
              loc="upper left", bbox_to_anchor=(1.01, 1.0), title=heading)  # fmt: skip
    ax.set_title(title or f"greedy episode, {len(path.states) - 1} steps, reward {path.reward:,.0f}")
    return fig


def _sets(visited: int) -> str:
    """The frontier's visited-sets bitmask in words: ``"sets 0, 1 visited"``, ``"no set visited"``."""
    sets = [str(i) for i in range(visited.bit_length()) if visited >> i & 1]
    return f"set{'s' if len(sets) > 1 else ''} {', '.join(sets)} visited" if sets else "no set visited"
