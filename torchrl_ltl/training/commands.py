"""The command that reproduces a finished run, from the config it recorded in ``metrics.json``."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir

from .builders import annealing_frames
from .configs import DQNConfig
from .validation import config_dict, flatten, load_config
from .worlds import run_length

__all__ = ["reproduce_command"]

#: Keys that do not change what a run learns or reports (where it writes, how it logs, how often it saves).
_IRRELEVANT = ("name", "seed", "run_dir", "resume", "threads", "device", "logger", "checkpoint", "outputs")


def reproduce_command(
    record: Mapping[str, Any],
    *,
    recipe: str = "recipes/dqn.py",
    config_dir: str | os.PathLike = "recipes/config",
    schema: type = DQNConfig,
) -> str:
    """``python <recipe> --config-name <name> seed=<k> <overrides>``: the run's experiment file with every setting
    the run used that the file (as it is now) does not give, so the command trains the same run.

    ε annealing counts by its effect: a run that annealed over 600,000 frames in frames and a file that
    anneals over a fraction of the same run length that comes to 600,000 need no override.

    Args:
        record: the run's config as recorded (``metrics["config"]``).
        recipe: the script, as the command shows it.
        config_dir: the recipes' config folder.
        schema: the recipe's config dataclass.
    """
    with initialize_config_dir(config_dir=str(Path(config_dir).resolve()), version_base="1.3"):
        current = load_config(compose(config_name=record["name"]), schema)
    ran = load_config(record, schema)
    length = run_length(ran)  # the command gives the run's length if the file does not
    flat = {"ran": _effective(ran, length), "now": _effective(current, length)}
    overrides = [
        f"{key}={_format(value)}"
        for key, value in flat["ran"].items()
        if not key.startswith(_IRRELEVANT) and flat["now"].get(key, value) != value
    ]
    return " ".join(["python", recipe, "--config-name", record["name"], "seed=<k>", *overrides])


def _effective(config: Any, length: int) -> dict[str, Any]:
    """The config as dotted keys, with the annealing frames it gives a run of ``length`` frames."""
    flat = flatten(config_dict(config))
    flat["exploration.annealing_frames"] = annealing_frames(config.exploration, length)
    flat.pop("exploration.annealing_fraction")
    return flat


def _format(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        return f"{value:_}"
    if isinstance(value, list):
        return "[" + ",".join(_format(v) for v in value) + "]"
    return str(value)
