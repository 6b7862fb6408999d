"""Pictures of a PL-POMDP's state for gymnasium's ``render_mode="rgb_array"``: one coloured square per state."""

from __future__ import annotations

import math

import numpy as np

from .plpomdp import PLPOMDP

__all__ = ["CELL_PIXELS", "state_image"]

#: Side of one state's square, in pixels.
CELL_PIXELS = 16

_EMPTY = np.array([235, 235, 235], dtype=np.uint8)
_WALL = np.array([60, 60, 60], dtype=np.uint8)
_AGENT = np.array([20, 20, 20], dtype=np.uint8)
# One colour per proposition (tab10); a label with several propositions mixes theirs.
_PALETTE = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75], [227, 119, 194],
     [127, 127, 127], [188, 189, 34], [23, 190, 207]],
    dtype=np.float64,
)  # fmt: skip


def _layout(model: PLPOMDP) -> tuple[tuple[int, int], list[tuple[int, int]], list[tuple[int, int]]]:
    """``(grid shape, cell of each state, wall cells)``: the map of a grid world, else a square-ish tiling."""
    grid = model.metadata.get("grid")
    if grid is not None:
        shape = tuple(grid.shape)
        cells = [tuple(cell) for cell in grid.cells]
        walls = [(r, c) for r in range(shape[0]) for c in range(shape[1]) if (r, c) not in set(cells)]
        return shape, cells, walls
    columns = math.ceil(math.sqrt(model.num_states))
    rows = math.ceil(model.num_states / columns)
    return (rows, columns), [divmod(s, columns) for s in range(model.num_states)], []


def _colour(label: int) -> np.ndarray:
    bits = [i for i in range(len(_PALETTE)) if label >> i & 1]
    if not bits:
        return _EMPTY
    return _PALETTE[bits].mean(0).astype(np.uint8)


def state_image(model: PLPOMDP, state: int | None, cell_pixels: int = CELL_PIXELS) -> np.ndarray:
    """``uint8 [H, W, 3]``: each state a square in the colour of its likeliest label, the agent a dark dot.

    Grid worlds are drawn on their map (walls dark grey); other models tile their states row-major.

    Examples:
        >>> from torchrl_ltl.envs import paper_gridworld
        >>> state_image(paper_gridworld("task"), 0).shape
        (160, 160, 3)
    """
    (rows, columns), cells, walls = _layout(model)
    image = np.empty((rows, columns, 3), dtype=np.uint8)
    image[:] = _WALL
    values, probs = model.label_distribution()
    likeliest = values.gather(1, probs.argmax(1, keepdim=True)).squeeze(1).tolist()
    for s, (r, c) in enumerate(cells):
        image[r, c] = _colour(int(likeliest[s]))
    for r, c in walls:
        image[r, c] = _WALL
    image = image.repeat(cell_pixels, 0).repeat(cell_pixels, 1)
    if state is not None:
        r, c = cells[int(state)]
        quarter = cell_pixels // 4
        image[r * cell_pixels + quarter : (r + 1) * cell_pixels - quarter,
              c * cell_pixels + quarter : (c + 1) * cell_pixels - quarter] = _AGENT  # fmt: skip
    return image
