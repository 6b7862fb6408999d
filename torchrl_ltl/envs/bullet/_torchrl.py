"""TorchRL view of :class:`OfficeBulletEnv`, with the keys and the ``"hold"`` input of the tabular office env."""

from __future__ import annotations

import torch
from torchrl.data import Unbounded
from torchrl.envs import Compose, GymWrapper, TensorDictPrimer, TransformedEnv
from torchrl.envs.libs.gym import default_info_dict_reader

from ..hold import HoldWrapper
from ._env import OfficeBulletEnv

__all__ = ["as_torchrl_env", "bullet_product_env"]

_INFO_KEYS = ("label", "state")


def _gym_wrapper(env: OfficeBulletEnv) -> GymWrapper:
    wrapped = GymWrapper(env, categorical_action_encoding=True)
    spec = {key: Unbounded(shape=(), dtype=torch.int64) for key in _INFO_KEYS}
    wrapped.set_info_dict_reader(default_info_dict_reader(list(spec), spec=spec))
    return wrapped


def as_torchrl_env(env: OfficeBulletEnv) -> HoldWrapper:
    """Wrap the gymnasium env for TorchRL with the tabular ``PLPOMDPEnv``'s keys.

    Gives integer ``"action"`` (``Categorical(4)``), ``"observation"``, ``"observation_index"``, and, from
    ``info``, ``"label"`` and ``"state"``; accepts the optional ``"hold"`` input (a held step changes nothing
    and gives reward 0, for the product's epsilon-jumps). ``aps`` (the label bit order) is reachable as
    ``wrapped.aps`` because the wrapper forwards attributes to the gymnasium env.

    Examples:
        >>> from torchrl_ltl.envs.bullet import OfficeBulletEnv, as_torchrl_env
        >>> env = as_torchrl_env(OfficeBulletEnv(success=1.0))
        >>> td = env.rollout(2, policy=lambda td: td.set("action", td["observation_index"] * 0 + 2))
        >>> td["next", "state"].tolist(), td["next", "label"].tolist(), env.aps[1]
        ([5, 6], [0, 16], 'b')
        >>> env.close()
    """
    if not isinstance(env, OfficeBulletEnv):
        raise TypeError(f"as_torchrl_env wraps an OfficeBulletEnv, got {type(env).__name__}")
    return HoldWrapper(_gym_wrapper(env))


def bullet_product_env(
    tabular_env: TransformedEnv, bullet: OfficeBulletEnv, *, seed: int | None = None
) -> TransformedEnv:
    """The PyBullet office behind a copy of a tabular office product env's transforms (product, window, history).

    A policy trained on ``tabular_env`` (e.g. from :func:`~torchrl_ltl.envs.make_product_env` on
    :func:`~torchrl_ltl.envs.office_model`) reads exactly the keys it was trained on, one env, unbatched.
    """
    transform = tabular_env.transform.clone()
    for part in transform.transforms if isinstance(transform, Compose) else [transform]:
        if isinstance(part, TensorDictPrimer):  # a recurrent network's memory: specs of one unbatched env
            part.primers = part.primers.reshape(tabular_env.batch_size.numel())[0]
    env = TransformedEnv(as_torchrl_env(bullet), transform)
    env.set_seed(seed)
    return env
