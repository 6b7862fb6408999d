"""Overhead camera (TinyRenderer, no GPU), path overlays and GIF animations."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import pybullet as p
from matplotlib.figure import Figure
from PIL import Image, ImageDraw

from ...errors import ConfigError

__all__ = ["OverheadCamera", "draw_path", "plot_office_path", "save_animation"]


class OverheadCamera:
    """A camera looking straight down on a rectangle of the ground, rendered on the CPU.

    Args:
        client: PyBullet physics client id.
        centre: world ``(x, y)`` the camera looks at.
        extent: half-size in metres of the square of ground that must fit in the image.
        size: image width and height in pixels.
        height: camera height in metres (higher gives less perspective on the walls).

    Examples:
        >>> import pybullet as p
        >>> from torchrl_ltl.envs.bullet import OverheadCamera
        >>> client = p.connect(p.DIRECT)
        >>> camera = OverheadCamera(client, (3.0, 3.0), 3.5, size=64)
        >>> camera.capture().shape
        (64, 64, 3)
        >>> camera.to_pixels([[3.0, 3.0, 0.0]]).round().tolist()  # the centre maps to the image centre
        [[32.0, 32.0]]
        >>> p.disconnect(client)
    """

    def __init__(
        self, client: int, centre: Sequence[float], extent: float, *, size: int = 320, height: float = 20.0
    ) -> None:
        if size < 8 or extent <= 0 or height <= 1.0:
            raise ConfigError(f"camera size {size} (>= 8 px), extent {extent} (> 0) or height {height} (> 1 m) invalid")
        self.client = client
        self.size = int(size)
        cx, cy = float(centre[0]), float(centre[1])
        self._view = p.computeViewMatrix([cx, cy, height], [cx, cy, 0.0], [0.0, 1.0, 0.0])
        fov = float(np.degrees(2.0 * np.arctan(extent / height)))
        self._projection = p.computeProjectionMatrixFOV(fov, 1.0, height / 4.0, height * 2.0)
        # pybullet returns column-major OpenGL matrices.
        self._matrix = np.reshape(self._projection, (4, 4)).T @ np.reshape(self._view, (4, 4)).T

    def capture(self) -> np.ndarray:
        """uint8 ``[size, size, 3]`` RGB image of the scene now."""
        _, _, rgba, _, _ = p.getCameraImage(
            self.size,
            self.size,
            self._view,
            self._projection,
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=self.client,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(self.size, self.size, 4)[..., :3].copy()

    def to_pixels(self, points: Sequence[Sequence[float]] | np.ndarray) -> np.ndarray:
        """Image ``(column, row)`` coordinates of world points ``[K, 3]`` (or ``[K, 2]`` on the ground)."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        if pts.shape[1] == 2:
            pts = np.hstack([pts, np.zeros((len(pts), 1))])
        clip = np.hstack([pts, np.ones((len(pts), 1))]) @ self._matrix.T
        ndc = clip[:, :2] / clip[:, 3:4]
        return np.stack([(ndc[:, 0] + 1.0) * self.size / 2.0, (1.0 - ndc[:, 1]) * self.size / 2.0], axis=1)


def draw_path(
    image: np.ndarray,
    pixels: np.ndarray,
    colour: tuple[int, int, int] = (20, 60, 220),
    width: int = 3,
    mark_ends: bool = True,
) -> np.ndarray:
    """A copy of ``image`` with the polyline through ``pixels`` drawn on it (start circle, end square outline).

    Examples:
        >>> import numpy as np
        >>> from torchrl_ltl.envs.bullet import draw_path
        >>> out = draw_path(np.zeros((20, 20, 3), np.uint8), np.array([[2.0, 10.0], [17.0, 10.0]]), colour=(255, 0, 0))
        >>> out[10, 9].tolist(), out[2, 2].tolist()  # on the line, far from it
        ([255, 0, 0], [0, 0, 0])
    """
    canvas = Image.fromarray(np.ascontiguousarray(image))
    draw = ImageDraw.Draw(canvas)
    points = [tuple(map(float, xy)) for xy in np.asarray(pixels)]
    if len(points) >= 2:
        draw.line(points, fill=tuple(colour), width=width, joint="curve")
    if mark_ends and points:
        r = width + 1
        (x0, y0), (x1, y1) = points[0], points[-1]
        draw.ellipse([x0 - r, y0 - r, x0 + r, y0 + r], outline=tuple(colour), width=2)
        draw.rectangle([x1 - r, y1 - r, x1 + r, y1 + r], outline=tuple(colour), width=2)  # robot stays visible
    return np.asarray(canvas)


def save_animation(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float = 8.0) -> str:
    """Write RGB frames as a looping GIF; returns the path.

    Examples:
        >>> import numpy as np, os, tempfile
        >>> from torchrl_ltl.envs.bullet import save_animation
        >>> frames = [np.full((8, 8, 3), v, np.uint8) for v in (0, 128, 255)]
        >>> path = save_animation(frames, os.path.join(tempfile.mkdtemp(), "a.gif"))
        >>> from PIL import Image; Image.open(path).n_frames
        3
    """
    if not frames:
        raise ConfigError("save_animation got no frames: record some (OfficeBulletEnv(record_every=...)) first")
    if fps <= 0:
        raise ConfigError(f"animation fps {fps!r} must be positive")
    images = [Image.fromarray(np.ascontiguousarray(f)) for f in frames]
    images[0].save(os.fspath(path), save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0)
    return os.fspath(path)


def plot_office_path(bullet, episodes, legs: Sequence[Sequence[str]], *, title: str | None = None) -> Figure:
    """The overhead camera image with the robot's path of each episode, coloured by the leg of the task.

    Args:
        bullet: the :class:`OfficeBulletEnv` that drove (its camera, scene and layout).
        episodes: per episode, the robot's path as segments ``(points [K, 2], leg)``, one per action.
        legs: the task's legs (rooms of each, e.g. :data:`~torchrl_ltl.envs.OFFICE_TASK_LEGS`).
        title: the figure's title.

    A circle marks where an episode started and a square where it ended; both are in the legend.
    """
    names = [f"to {' or '.join(leg)}" for leg in legs] + ["task done"]
    fig = Figure(figsize=(7.2, 5.2), constrained_layout=True)
    ax = fig.add_subplot()
    ax.imshow(bullet.camera.capture())
    layout, camera = bullet.layout, bullet.camera
    for room in layout.rooms:  # the name in the upper part of the room's cell, clear of the path
        centre = bullet.scene.cell_centre(layout.resolve_cell(room)) + (0.0, 0.3 * bullet.scene.geometry.cell_size)
        ax.text(*camera.to_pixels([centre])[0], room, ha="center", va="center", fontsize=11, alpha=0.7)
    # The robot drives through cell centres: each leg is shifted a little so that legs over one route stay visible.
    shift = camera.size / 160
    shown = set()
    for episode in episodes:
        for points, leg in episode:
            if len(points) < 2:
                continue  # the robot did not move (a wall ahead, or the noise said stay)
            pixels = camera.to_pixels(points) + shift * (leg - (len(legs) - 1) / 2)
            label = None if leg in shown else names[leg]
            shown.add(leg)
            ax.plot(pixels[:, 0], pixels[:, 1], color=f"C{leg}", lw=2, alpha=0.85, label=label)
        starts = [points for points, _ in episode if len(points)]
        if starts:
            first, last = camera.to_pixels(starts[0][:1]), camera.to_pixels(starts[-1][-1:])
            ax.plot(*first.T, marker="o", ms=9, mfc="none", mec="k", mew=2, ls="none",
                    label=None if "start" in shown else "episode start")  # fmt: skip
            ax.plot(*last.T, marker="s", ms=9, mfc="none", mec="k", mew=2, ls="none",
                    label=None if "start" in shown else "episode end")  # fmt: skip
            shown.add("start")
    ax.set_axis_off()
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, title="leg of the task")
    ax.set_title(title, fontsize=10)
    return fig
