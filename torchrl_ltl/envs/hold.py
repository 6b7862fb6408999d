"""HoldWrapper: a per-row ``"hold"`` input for any TorchRL env, so the product's ε-jumps never move the world."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Categorical
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.batched_envs import BatchedEnvBase

from ..errors import ConfigError
from .plpomdp_env import PLPOMDPEnv
from .warehouse_env import WarehouseEnv

__all__ = ["HoldWrapper", "has_hold_input", "steps_rows_apart"]

# Envs whose own ``_step`` honours TorchRL's partial-step mask ``"_step"`` row by row.
_PARTIAL_STEP_ENVS = (BatchedEnvBase, PLPOMDPEnv, WarehouseEnv)


def has_hold_input(env: EnvBase, hold_key: NestedKey = "hold") -> bool:
    """Whether ``env`` takes a per-row ``hold_key`` input (in its state spec), as :class:`PLPOMDPEnv` does.

    Examples:
        >>> from torchrl_ltl.envs import PLPOMDPEnv, paper_gridworld
        >>> has_hold_input(PLPOMDPEnv(paper_gridworld("goal")))
        True
    """
    return hold_key in env.full_state_spec.keys(True, True)


def steps_rows_apart(env: EnvBase) -> bool:
    """Whether ``env`` can step some of its rows and leave the others as they are.

    True for envs with one row (batch size ``[]`` or ``[1]``), for ``SerialEnv`` / ``ParallelEnv`` (one
    worker per row) and for the library's batched worlds, also behind a ``TransformedEnv``.

    Examples:
        >>> from torchrl.envs import GymEnv, SerialEnv
        >>> steps_rows_apart(GymEnv("CartPole-v1")), steps_rows_apart(SerialEnv(2, lambda: GymEnv("CartPole-v1")))
        (True, True)
    """
    while isinstance(env, TransformedEnv):
        if env.batch_size.numel() <= 1:
            return True
        env = env.base_env
    return env.batch_size.numel() <= 1 or isinstance(env, _PARTIAL_STEP_ENVS)


class HoldWrapper(EnvBase):
    """Any TorchRL env with a per-row ``hold_key`` input: held rows are not stepped, their data carry over.

    :class:`~torchrl_ltl.transforms.LDGBAProduct` with ``epsilon="action"`` holds the world on the rows that
    take an ε-jump, so only the automaton state ``q`` moves. :class:`~torchrl_ltl.envs.PLPOMDPEnv` has that
    input; this wrapper gives it to any other env (a ``GymWrapper`` of MiniGrid, a lab simulator, a
    ``SerialEnv`` / ``ParallelEnv`` of them). On a step, rows where ``hold_key`` is True are left out of
    the wrapped env's step (TorchRL's partial-step mask ``"_step"``; if every row is held the wrapped env
    is not called at all); their ``("next", ...)`` entries are the root ones carried over: same observation
    keys, reward 0, the same done flags. The other rows step as usual. ``hold_key`` is also an output,
    always False, so a hold never lingers in a batched env's buffers.

    The wrapped env must be able to step some rows only (see :func:`steps_rows_apart`): an env with one
    row, a ``SerialEnv`` / ``ParallelEnv``, or one of the library's batched worlds. A vectorised env that
    steps all its rows at once cannot hold some of them; build it as a ``SerialEnv`` / ``ParallelEnv`` of
    one-row envs instead.

    Args:
        env: the env to wrap.
        hold_key: the input key (default ``"hold"``, what :class:`~torchrl_ltl.transforms.LDGBAProduct`
            writes).

    Raises:
        ConfigError: ``env`` is not a TorchRL env, already has ``hold_key``, or cannot step rows apart.

    Examples:
        >>> import torch
        >>> from torchrl.envs import GymEnv
        >>> env = HoldWrapper(GymEnv("CartPole-v1"))
        >>> _ = env.set_seed(0)
        >>> td = env.reset()
        >>> td["action"] = env.action_spec.zero()
        >>> td["hold"] = torch.tensor(True)
        >>> out = env.step(td)["next"]
        >>> bool((out["observation"] == td["observation"]).all()), out["reward"].item()
        (True, 0.0)
    """

    def __init__(self, env: EnvBase, hold_key: NestedKey = "hold") -> None:
        if not isinstance(env, EnvBase):
            raise ConfigError(
                f"HoldWrapper: env must be a TorchRL EnvBase, got {type(env).__name__}; wrap a gymnasium env "
                "first, e.g. torchrl.envs.GymWrapper(gym_env)."
            )
        if has_hold_input(env, hold_key):
            raise ConfigError(
                f"HoldWrapper: {type(env).__name__} already takes a {hold_key!r} input; use it unwrapped."
            )
        if not steps_rows_apart(env):
            raise ConfigError(
                f"HoldWrapper: {type(env).__name__} has batch size {list(env.batch_size)} and steps all its rows "
                "at once, so it cannot hold some of them. Build it as SerialEnv(N, make_env) or "
                "ParallelEnv(N, make_env) of one-row envs."
            )
        super().__init__(device=env.device, batch_size=env.batch_size)
        self.env = env
        self.hold_key = hold_key
        output_spec = env.output_spec.clone()
        input_spec = env.input_spec.clone()
        flag = Categorical(2, shape=env.batch_size, dtype=torch.bool, device=env.device)
        output_spec["full_observation_spec", hold_key] = flag.clone()
        input_spec["full_state_spec", hold_key] = flag
        self.__dict__["_output_spec"] = output_spec
        self.__dict__["_input_spec"] = input_spec
        self._batch_locked = env.batch_locked

    def __getattr__(self, name: str):
        # Public attributes of the wrapped env (e.g. ``aps``) read through, as TransformedEnv's do.
        try:
            return super().__getattr__(name)
        except AttributeError:
            env = self.__dict__.get("_modules", {}).get("env")
            if env is None or name.startswith("_"):
                raise
            return getattr(env, name)

    def _carried(self, tensordict: TensorDictBase) -> TensorDictBase:
        """The ``("next", ...)`` entries of held rows: root observations and done flags, reward 0."""
        out = self.full_observation_spec.zero()
        out.update(self.full_done_spec.zero())
        out.update(self.full_reward_spec.zero())
        keys = [key for key in out.keys(True, True) if key in tensordict.keys(True, True)]
        out.update(tensordict.select(*keys).clone())
        out.set(self.hold_key, torch.zeros(self.batch_size, dtype=torch.bool, device=self.device))
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        hold = tensordict.get(self.hold_key, None)
        move = tensordict.get("_step", None)
        if hold is not None:
            hold = hold.reshape(self.batch_size).bool()
            move = ~hold if move is None else move.reshape(self.batch_size) & ~hold
        if move is not None and not move.any():
            return self._carried(tensordict)
        tensordict_in = tensordict.exclude(self.hold_key, "_step", "next")
        if move is not None and not move.all():
            tensordict_in.set("_step", move)
        next_tensordict = self.env.step(tensordict_in).get("next")
        next_tensordict.set(self.hold_key, torch.zeros(self.batch_size, dtype=torch.bool, device=self.device))
        if move is not None and not move.all():
            # Batched envs fill skipped rows themselves; overwriting keeps the carried-over contract exact.
            carried = self._carried(tensordict)
            next_tensordict = next_tensordict.select(*carried.keys(True, True), strict=False)
            next_tensordict[~move] = carried[~move]
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if tensordict is not None:
            tensordict = tensordict.exclude(self.hold_key)
        out = self.env.reset(tensordict, **kwargs)
        out.set(self.hold_key, torch.zeros(self.batch_size, dtype=torch.bool, device=self.device))
        return out

    def _set_seed(self, seed: int | None) -> None:
        self.env.set_seed(seed)

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.env.close(raise_if_closed=raise_if_closed)
        self.is_closed = True

    def __repr__(self) -> str:
        return f"{type(self).__name__}(env={self.env}, hold_key={self.hold_key!r})"
