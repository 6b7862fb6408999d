"""Checks of the inputs every public entry point shares: seeds, devices, finite numbers, step counts."""

from __future__ import annotations

import math

import torch

from .errors import ConfigError

__all__ = ["check_device", "check_finite", "check_gamma", "check_seed", "check_steps"]

#: Seeds are 64-bit unsigned integers (``torch.Generator.manual_seed``'s range).
SEED_LIMIT = 2**64


def check_seed(seed: object, owner: str) -> int | None:
    """``seed`` if it is ``None`` or an integer in ``[0, 2**64)``.

    Examples:
        >>> check_seed(7, "PLPOMDPEnv"), check_seed(None, "PLPOMDPEnv")
        (7, None)
        >>> check_seed(-1, "PLPOMDPEnv")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_ltl.errors.ConfigError: PLPOMDPEnv: seed=-1 must be an integer in [0, 2**64) or None; ...
    """
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < SEED_LIMIT:
        raise ConfigError(f"{owner}: seed={seed!r} must be an integer in [0, 2**64) or None; pass e.g. seed=0.")
    return seed


def check_device(device: object, owner: str = "device") -> torch.device:
    """``device`` as a ``torch.device`` this machine has.

    Examples:
        >>> check_device("cpu")
        device(type='cpu')
        >>> check_device("gpu")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_ltl.errors.ConfigError: device='gpu' is not a torch device ...
    """
    prefix = "" if owner == "device" else f"{owner}: "
    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError):
        raise ConfigError(f"{prefix}device={device!r} is not a torch device (e.g. cpu, cuda, cuda:1).") from None
    if parsed.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"{prefix}device={device!r} but this machine has no CUDA device; use device=cpu.")
    if parsed.type == "cuda" and parsed.index is not None and parsed.index >= torch.cuda.device_count():
        raise ConfigError(f"{prefix}device={device!r} but this machine has {torch.cuda.device_count()} CUDA device(s).")
    return parsed


def check_finite(name: str, value: object, owner: str) -> float:
    """``value`` as a float if it is a finite real number.

    Examples:
        >>> check_finite("reward", float("nan"), "Oracle")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_ltl.errors.ConfigError: Oracle: reward=nan must be a finite number, ...
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{owner}: {name}={value!r} must be a finite number, e.g. {name}=10.0.")
    return float(value)


def check_gamma(gamma: object, owner: str) -> float:
    """``gamma`` as a float if it is a real number strictly between 0 and 1 (value iteration needs ``gamma < 1``).

    Examples:
        >>> check_gamma(1.0, "Oracle")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_ltl.errors.ConfigError: Oracle: gamma=1.0 must lie strictly between 0 and 1 ...
    """
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0.0 < gamma < 1.0:
        raise ConfigError(f"{owner}: gamma={gamma!r} must lie strictly between 0 and 1 for value iteration.")
    return float(gamma)


def check_steps(steps: object, owner: str, *, minimum: int = 0) -> int:
    """``steps`` if it is an integer ``>= minimum``.

    Examples:
        >>> check_steps(-5, "Oracle.expected")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_ltl.errors.ConfigError: Oracle.expected: steps=-5 must be an integer >= 0 ...
    """
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < minimum:
        raise ConfigError(f"{owner}: steps={steps!r} must be an integer >= {minimum} (world moves per episode).")
    return steps
