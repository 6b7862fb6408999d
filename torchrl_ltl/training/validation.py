"""From a composed Hydra config to the recipe's typed config object, every value checked."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, TypeVar

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from ..errors import ConfigError

__all__ = ["config_dict", "flatten", "load_config"]

T = TypeVar("T")


def load_config(cfg: DictConfig | Mapping[str, Any], schema: type[T]) -> T:
    """The config as a ``schema`` object (:mod:`torchrl_ltl.training.configs`), every value checked.

    Types, choices and unknown keys are the schema's (OmegaConf checks them); ranges come from each field's
    metadata (``low`` / ``high``, see :func:`~torchrl_ltl.training.configs.knob`), and each section's
    ``check(prefix)`` method checks what spans several keys.

    Args:
        cfg: a config composed by Hydra from the schema, or a plain mapping of overrides of the defaults.
        schema: the recipe's config dataclass (e.g. :class:`~torchrl_ltl.training.DQNConfig`).

    Raises:
        ConfigError: naming the dotted key, its value and what is expected.

    Examples:
        >>> from torchrl_ltl.training import DQNConfig
        >>> load_config({"optim": {"lr": 0.01}}, DQNConfig).optim.lr
        0.01
        >>> load_config({"optim": {"lr": -1.0}}, DQNConfig)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_ltl.errors.ConfigError: optim.lr=-1.0: expected a number in (0, inf); ...
        >>> load_config({"optim": {"lrr": 0.01}}, DQNConfig)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_ltl.errors.ConfigError: Key 'lrr' not in 'OptimConfig' (full key: optim.lrr); ...
    """
    try:
        typed = OmegaConf.merge(OmegaConf.structured(schema), cfg)
        config = OmegaConf.to_object(typed)
    except OmegaConfBaseException as error:
        message = str(error).splitlines()[0]
        key = getattr(error, "full_key", None)
        where = f" (full key: {key})" if key else ""
        raise ConfigError(
            f"{message}{where}; fix the config or override it on the command line (the keys, types and choices are "
            f"those of {schema.__module__}.{schema.__name__})."
        ) from None
    _check(config, "")
    return config


def config_dict(config: Any) -> dict[str, Any]:
    """A config object as plain JSON-able data (choices as their strings).

    Examples:
        >>> from torchrl_ltl.training import DQNConfig
        >>> config_dict(DQNConfig())["env"]["reward_mode"]
        'frontier'
    """
    return OmegaConf.to_container(OmegaConf.structured(config), resolve=True, enum_to_str=True)


def flatten(node: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested config record as dotted keys.

    Examples:
        >>> flatten({"optim": {"lr": 0.1}, "seed": 0})
        {'optim.lr': 0.1, 'seed': 0}
    """
    flat: dict[str, Any] = {}
    for key, value in node.items():
        if isinstance(value, Mapping):
            flat |= flatten(value, f"{prefix}{key}.")
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _check(node: Any, prefix: str) -> None:
    known = {item.name for item in dataclasses.fields(node)}
    extra = sorted(set(vars(node)) - known)
    if extra:  # a key added with Hydra's "+key=value": OmegaConf would carry it along unread
        raise ConfigError(
            f"Key {extra[0]!r} not in {type(node).__name__!r} (full key: {prefix}{extra[0]}); the recipe would never "
            f"read it. The keys of {prefix.rstrip('.') or 'the config'} are {sorted(known)}."
        )
    for item in dataclasses.fields(node):
        value, key = getattr(node, item.name), f"{prefix}{item.name}"
        if dataclasses.is_dataclass(value):
            _check(value, f"{key}.")
        elif item.metadata:
            for element in value if isinstance(value, list) else [value]:
                _check_range(key, value, element, **item.metadata)
    check = getattr(node, "check", None)
    if check is not None:
        check(prefix.rstrip("."))


def _check_range(key: str, value: Any, element: Any, *, low, high, open_low, open_high) -> None:
    if element is None:
        return
    interval = (
        f"{'(' if open_low else '['}{'-inf' if low is None else _number(low)}, "
        f"{'inf' if high is None else _number(high)}{')' if open_high or high is None else ']'}"
    )
    kind = "an integer" if isinstance(element, int) else "a number"
    finite = not isinstance(element, float) or math.isfinite(element)
    too_low = low is not None and (element <= low if open_low else element < low)
    too_high = high is not None and (element >= high if open_high else element > high)
    if not finite or too_low or too_high:
        what = f"{kind} in {interval}" + (" for each entry" if isinstance(value, list) else "")
        raise ConfigError(f"{key}={value!r}: expected {what}; fix the config or override it, e.g. {key}=<value>.")


def _number(value: float) -> str:
    return f"{value:,}" if isinstance(value, int) else f"{value:g}"
