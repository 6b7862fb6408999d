"""The paths figure of the warehouse: both agents' greedy routes on the map, round by round, as in the paper.

Matplotlib's object-oriented API (``matplotlib.figure.Figure``), no pyplot state, no display needed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..envs import Warehouse
from ..errors import ConfigError
from .rollout import _positive

__all__ = ["AgentPaths", "plot_agent_paths", "record_agent_paths"]

#: The paper's colours: the red agent (0) and the yellow agent (1).
AGENT_COLOURS = ("#d62728", "#f2b701")
_CELL_COLOURS = {"floor": "#ffffff", "wall": "#4d4d4d", "package": "#a6a6a6", "a": "#9ecae1", "b": "#a1d99b"}
_STATE_STYLES = ("--", "-", ":", "-.")


@dataclass(frozen=True)
class AgentPaths:
    """One greedy episode of every agent of the warehouse.

    Attributes:
        states: per time step (the reset first, ``T + 1`` entries), each agent's cell id.
        q: per time step, each agent's automaton state.
        visited: per time step, each agent's frontier visited-sets bitmask (``None`` without frontier).
        picked_up, delivered: per step (``T``), whether each agent picked up / delivered a box on it.
        moved: per step, whether each agent moved (``False`` on its ε-jumps, when the world held it).
        reward: each agent's accumulated reward.
    """

    states: list[list[int]]
    q: list[list[int]]
    visited: list[list[int]] | None
    picked_up: list[list[bool]]
    delivered: list[list[bool]]
    moved: list[list[bool]]
    reward: list[float]

    @property
    def num_agents(self) -> int:
        return len(self.states[0])

    def rounds(self) -> list[tuple[int, int, bool]]:
        """``(start, end, complete)`` steps of each team round: it ends when every agent delivered once more.

        Boxes re-appear only once every agent delivered (the warehouse's box rule), so rounds are the
        natural panels of the paths figure; an unfinished last round (``complete`` False) ends at the
        last step.
        """
        delivered = np.cumsum(np.asarray(self.delivered, dtype=int), axis=0).min(-1)  # [T]
        bounds, start = [], 0
        for t in range(len(delivered)):
            if delivered[t] > len(bounds):
                bounds.append((start, t + 1, True))
                start = t + 1
        if start < len(delivered):
            bounds.append((start, len(delivered), False))
        return bounds


def record_agent_paths(
    env: EnvBase,
    policy: TensorDictModuleBase,
    *,
    steps: int,
    seed: int = 0,
    group: str = "agents",
    pickup: str = "a",
    delivery: str = "b",
) -> AgentPaths:
    """One greedy episode of a joint ``policy`` on the first row of the multi-agent warehouse stack.

    Runs ``steps`` env steps or until the episode ends, under ``ExplorationType.DETERMINISTIC`` and
    ``torch.no_grad()``; the env is seeded with ``seed`` and torch's global generator is forked. Reads
    ``(group, "state" | "q" | "label" | "epsilon_step" | "reward")`` (``"visited"`` when present).

    Examples:
        >>> from torchrl_ltl.envs import Warehouse
        >>> from torchrl_ltl.evaluation import JointOracle
        >>> from torchrl_ltl.envs import make_warehouse_env
        >>> world = Warehouse("a . b\\n0 . 1")
        >>> env = make_warehouse_env(1, world=world, seed=0)
        >>> paths = record_agent_paths(env, JointOracle(world).policy(), steps=12)
        >>> len(paths.states), paths.num_agents, len(paths.rounds()) >= 2
        (13, 2, True)
    """
    steps = _positive("steps", steps)
    aps = tuple(getattr(env.base_env, "aps", ()))
    if pickup not in aps or delivery not in aps:
        raise ConfigError(f"record_agent_paths: the world's propositions {list(aps)} lack {pickup!r} or {delivery!r}.")
    with torch.random.fork_rng(devices=[]), set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        torch.manual_seed(seed)
        env.set_seed(seed)
        rollout = env.rollout(steps, policy, break_when_any_done=True)[0]
    first, nxt = rollout[0].get(group), rollout.get(("next", group))

    def series(key: str) -> list[list[int]]:
        return [first.get(key).tolist()] + nxt.get(key).tolist()

    moved = ~nxt.get("epsilon_step")
    label = nxt.get("label")
    return AgentPaths(
        states=series("state"),
        q=series("q"),
        visited=series("visited") if "visited" in first.keys() else None,
        picked_up=((label >> aps.index(pickup) & 1).bool() & moved).tolist(),
        delivered=((label >> aps.index(delivery) & 1).bool() & moved).tolist(),
        moved=moved.tolist(),
        reward=nxt.get("reward").sum(0).reshape(-1).tolist(),
    )


def plot_agent_paths(
    world: Warehouse,
    paths: AgentPaths,
    *,
    rounds: int = 3,
    colours: Sequence[str] = AGENT_COLOURS,
    title: str | None = None,
    jitter: float = 0.18,
    seed: int = 0,
) -> Figure:
    """Both agents' paths on the warehouse map, one panel per team round (the paper's Fig. "paths").

    Agent 0 is red and agent 1 yellow (``colours``); the line style of each move is the automaton state
    it was taken in (with the paper's ``GF(a & F b)`` automaton: dashed in ``q0``, heading for a box;
    solid in ``q1``, carrying it), so a panel shows each agent's way to a pick-up spot and on to the
    conveyor. A circle marks where an agent starts the panel, ``^`` a pick-up, ``s`` a delivery, and a
    number the steps an agent stayed put in a cell (waiting for its partner or for boxes). Moves are
    shifted by a small random offset per step so that repeated passes stay visible. Walls are dark grey,
    immovable packages light grey, pick-up spots ``a`` blue, drop-off spots ``b`` green.

    Args:
        world: the warehouse the paths were recorded in.
        paths: from :func:`record_agent_paths`.
        rounds: panels: the first ``rounds`` team rounds (:meth:`AgentPaths.rounds`), fewer if the
            episode has fewer.
        colours: one colour per agent.
        title: figure title (default: the steps and boxes delivered).
        jitter: largest offset of a move from the cell centres, in cells.
        seed: seed of the offsets.

    Examples:
        >>> paths = AgentPaths(states=[[0, 1], [1, 2]], q=[[0, 0], [1, 0]], visited=None,
        ...                    picked_up=[[True, False]], delivered=[[False, False]], moved=[[True, True]],
        ...                    reward=[10.0, 0.0])
        >>> fig = plot_agent_paths(Warehouse(), paths)
        >>> len(fig.axes), fig.axes[0].get_title()
        (1, 'steps 0-1 (unfinished round)')
    """
    rounds = _positive("rounds", rounds)
    if len(colours) < paths.num_agents:
        raise ConfigError(f"plot_agent_paths: {paths.num_agents} agents but {len(colours)} colours.")
    panels = paths.rounds()[:rounds]
    fig = Figure(figsize=(3.6 * len(panels) + 1.8, 4.2), constrained_layout=True)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    keys = [tuple(k) for k in np.stack([paths.q, paths.visited or np.zeros_like(paths.q)], -1).reshape(-1, 2)]
    order = sorted(set(keys))
    style = {key: _STATE_STYLES[i % len(_STATE_STYLES)] for i, key in enumerate(order)}
    cells = np.array([[world.cells[s] for s in step] for step in paths.states], dtype=float)  # [T+1, agents, 2]
    points = cells + np.random.default_rng(seed).uniform(-jitter, jitter, size=cells.shape)
    for index, (ax, (start, end, complete)) in enumerate(zip(axes, panels, strict=True)):
        _draw_map(ax, world)
        for agent in range(paths.num_agents):
            colour = colours[agent]
            for t in range(start, end):
                key = (paths.q[t][agent], 0 if paths.visited is None else paths.visited[t][agent])
                ax.plot(points[t : t + 2, agent, 1], points[t : t + 2, agent, 0], color=colour, lw=1.6,
                        ls=style[key], alpha=0.9)  # fmt: skip
            ax.plot(*points[start, agent, ::-1], "o", color=colour, ms=7, mec="k", mew=0.6)
            for t in range(start, end):
                for flag, marker in ((paths.picked_up, "^"), (paths.delivered, "s")):
                    if flag[t][agent]:
                        ax.plot(*points[t + 1, agent, ::-1], marker, color=colour, ms=8, mec="k", mew=0.6)
            for cell, count in _waits(paths.states, agent, start, end).items():
                r, c = world.cells[cell]
                ax.annotate(f"{count}", (c, r), xytext=(6 - 12 * agent, 6), textcoords="offset points",
                            fontsize=7, color=colour, fontweight="bold")  # fmt: skip
        span = f"steps {start}-{end}"
        ax.set_title(f"round {index + 1}: {span}" if complete else f"{span} (unfinished round)", fontsize=9)
    handles = [Line2D([], [], color=colours[i], lw=2, label=f"agent {i}") for i in range(paths.num_agents)]
    for key in order:
        name = f"q{key[0]}" if paths.visited is None else f"q{key[0]}, visited {key[1]:0b}"
        handles.append(Line2D([], [], color="k", lw=1.2, ls=style[key], label=name))
    handles += [Line2D([], [], color="grey", marker=m, ls="none", mec="k", label=n)
                for m, n in (("o", "panel start"), ("^", "pick-up (a)"), ("s", "delivery (b)"))]  # fmt: skip
    axes[-1].legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    delivered = np.asarray(paths.delivered, dtype=int).sum(0).tolist()
    fig.suptitle(title or f"greedy episode, {len(paths.states) - 1} steps, boxes delivered {delivered}", fontsize=10)
    return fig


def _waits(states: list[list[int]], agent: int, start: int, end: int) -> dict[tuple[int, int], int]:
    """``{cell id: steps}`` where the agent stayed put within the steps ``[start, end)``."""
    waits: dict[int, int] = {}
    for t in range(start, end):
        if states[t + 1][agent] == states[t][agent]:
            waits[states[t][agent]] = waits.get(states[t][agent], 0) + 1
    return waits


def _draw_map(ax, world: Warehouse) -> None:
    grid = world.grid
    rows, cols = world.shape
    kinds = list(_CELL_COLOURS)
    image = np.zeros((rows, cols), dtype=int)
    for r in range(rows):
        for c in range(cols):
            symbol = grid.symbol((r, c))
            kind = {"#": "wall", "P": "package", "a": "a", "b": "b"}.get(symbol, "floor")
            image[r, c] = kinds.index(kind)
            if kind in ("a", "b"):
                ax.text(c, r, symbol, ha="center", va="center", fontsize=10, color="#555555")
    ax.imshow(image, cmap=ListedColormap(list(_CELL_COLOURS.values())), vmin=0, vmax=len(kinds) - 1)
    ax.set_xticks(np.arange(-0.5, cols, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, rows, 1), minor=True)
    ax.grid(which="minor", color="#bbbbbb", lw=0.5)
    ax.tick_params(which="both", length=0, labelsize=7)
    ax.set_xticks(range(cols))
    ax.set_yticks(range(rows))
