"""Where an env's proposition names are: a labelling transform, the env itself, or a worker of a batched env."""

from __future__ import annotations

from collections.abc import Iterator

from tensordict.utils import NestedKey
from torchrl.envs import Compose, EnvBase, Transform, TransformedEnv
from torchrl.envs.batched_envs import BatchedEnvBase

__all__ = ["read_aps"]


def _flat(transform: Transform) -> Iterator[Transform]:
    if isinstance(transform, Compose):
        for t in transform.transforms:
            yield from _flat(t)
    else:
        yield transform


def _names(value) -> tuple[str, ...] | None:
    if isinstance(value, (tuple, list)) and value and all(isinstance(p, str) for p in value):
        return tuple(value)
    return None


def read_aps(env: EnvBase, label_key: NestedKey = "label") -> tuple[str, ...] | None:
    """The proposition names (label bit order) of ``env``'s ``label_key``, or None where none are declared.

    Looked up, outermost first: a transform writing ``label_key`` with an ``aps`` attribute (such as
    :class:`~torchrl_ltl.transforms.Labeller`); the env's own ``aps`` (as
    :class:`~torchrl_ltl.envs.PLPOMDPEnv` and the gymnasium envs of the library have); for a
    ``SerialEnv`` / ``ParallelEnv``, the names of one worker, built from its factory (workers are not
    started, and all workers of one batched env label the same propositions).
    """
    while isinstance(env, TransformedEnv):
        for transform in reversed(list(_flat(env.transform))):
            if label_key in transform.out_keys and _names(getattr(transform, "aps", None)):
                return tuple(transform.aps)
        env = env.base_env
    if isinstance(env, BatchedEnvBase):
        worker = env.create_env_fn[0](**env.create_env_kwargs[0])
        try:
            return read_aps(worker, label_key)
        finally:
            worker.close()
    inner = getattr(env, "env", None)  # HoldWrapper and similar wrappers of a TorchRL env
    if isinstance(inner, EnvBase):
        return read_aps(inner, label_key)
    return _names(getattr(env, "aps", None))
