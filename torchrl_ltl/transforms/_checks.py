"""Argument checks and small helpers shared by the transforms."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Bounded, Categorical, Composite, TensorSpec

from ..errors import ConfigError, NoParentEnvError
from ..modules._checks import positive_int

#: Why a root entry can be missing at step time.
ROOT_HINT = "the root state written by reset(); step from the tensordict reset() or step_mdp() returned"

__all__ = [
    "ROOT_HINT",
    "group_of",
    "keep_unreset",
    "parent_env",
    "positive_int",
    "require",
    "spec_entry",
    "vocab_size",
]


def group_of(key: NestedKey) -> tuple[str, ...]:
    """The (sub-)tensordict that holds ``key``: ``()`` for a root key, ``("agents",)`` for ``("agents", "x")``.

    Its batch dims are the dims the transforms treat as batch (``[N]`` at the root, ``[N, agents]`` inside
    an agent group); what follows them is the entry's own shape.
    """
    return () if isinstance(key, str) else tuple(key[:-1])


def spec_entry(spec: Composite, key: NestedKey, owner: str, hint: str) -> TensorSpec:
    """The leaf ``key`` of ``spec``, or a :class:`ConfigError` listing the keys that are there."""
    if key not in spec.keys(True, True):
        present = sorted(str(k) for k in spec.keys(True, True))
        raise ConfigError(f"{owner}: the env has no {key!r} in its specs ({hint}); keys present: {present}.")
    return spec[key]


def vocab_size(spec: TensorSpec, key: NestedKey, owner: str) -> int:
    """Number of integer ids of a ``Categorical`` (``n``) or integer ``Bounded`` (``high + 1``) spec."""
    if isinstance(spec, Categorical):
        return int(spec.space.n)
    if isinstance(spec, Bounded) and not spec.dtype.is_floating_point and int(spec.space.low.min()) >= 0:
        return int(spec.space.high.max()) + 1
    raise ConfigError(
        f"{owner}: {key!r} must be an integer id with a Categorical or non-negative Bounded spec, got {spec}."
    )


def keep_unreset(tensordict: TensorDictBase, key: NestedKey, fresh: torch.Tensor) -> torch.Tensor:
    """``fresh`` on the rows being reset, the input's current value elsewhere (partial resets).

    TorchRL merges non-reset rows back itself when the input carries ``key``; doing it here too keeps
    nested batched envs (whose workers receive only the state keys) right.
    """
    reset = tensordict.get("_reset", None)
    if reset is None:
        return fresh
    old = tensordict.get(key, None)
    if old is None:
        return fresh
    reset = reset.reshape(tensordict.batch_size)
    return torch.where(reset.reshape(*reset.shape, *([1] * (fresh.dim() - reset.dim()))), fresh, old)


def require(tensordict: TensorDictBase, key: NestedKey, owner: str, hint: str) -> torch.Tensor:
    """``tensordict[key]``, or a :class:`ConfigError` listing the keys that are there."""
    value = tensordict.get(key, None)
    if value is None:
        present = sorted(str(k) for k in tensordict.keys(True, True))
        raise ConfigError(f"{owner}: the env's data has no {key!r} ({hint}); keys present: {present}.")
    return value


def parent_env(transform, why: str):
    """``transform.parent``, or a :class:`NoParentEnvError` saying what it needed the env for."""
    parent = transform.parent
    if parent is None:
        raise NoParentEnvError(
            f"{type(transform).__name__}: not attached to an env, which it needs {why}; put it in a "
            "TransformedEnv(env, ...) (or a Compose inside one)."
        )
    return parent
