"""PreviousAction: the observation with the one-hot of the last world move appended."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Bounded, Composite, TensorSpec, Unbounded

from ..errors import ConfigError
from ._checks import ROOT_HINT, keep_unreset, positive_int, require, spec_entry
from ._state import TensorDictStateTransform

__all__ = ["PreviousAction"]


class PreviousAction(TensorDictStateTransform):
    """``out_key = cat(in_key, one_hot(last world move))``: ``[*B, F]`` observations become ``[*B, F + A]``.

    Under partial observation the moves taken are part of what the agent knows: with them a window of
    observations becomes a window of (move, observation) pairs, from which an agent can dead-reckon where
    the observations alone alias (the one-direction office). At reset the move part is all zeros. On rows
    where ``("next", epsilon_step_key)`` is True (an ε-jump of :class:`LDGBAProduct`: the world did not
    move) the move part keeps its previous value, so it always names the last *world* move; the ε actions
    (``action >= num_actions``) must come with that flag. Put it after the product and before
    :class:`ObservationWindow` (with ``in_key=out_key`` of this transform) in a ``Compose``.

    ``out_key`` is state (observation and state specs), like the window; calling the transform offline on a
    transition recomputes ``("next", out_key)``, and on a first step (no root ``out_key``) starts it as a
    reset does.

    Args:
        num_actions: ``A``, the world's moves (not counting ε-jump actions).
        in_key: the per-step observation features, float ``[*B, F]``.
        out_key: the observation with the move appended.
        action_key: the action the agent took (world moves ``0 .. A - 1``, then the ε-jumps).
        epsilon_step_key: the bool ``[*B]`` flag of steps on which the world was held (a missing flag
            means every row moved).

    Examples:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl_ltl.envs import PLPOMDPEnv, paper_gridworld
        >>> env = TransformedEnv(PLPOMDPEnv(paper_gridworld("goal"), num_envs=2, seed=0), PreviousAction(4))
        >>> td = env.reset()
        >>> td["observation_and_action"].shape, td["observation_and_action"][:, 20:].sum().item()
        (torch.Size([2, 24]), 0.0)
        >>> td["action"] = torch.tensor([1, 3])
        >>> env.step(td)["next", "observation_and_action"][:, 20:].tolist()
        [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    """

    def __init__(
        self,
        num_actions: int,
        in_key: NestedKey = "observation",
        out_key: NestedKey = "observation_and_action",
        *,
        action_key: NestedKey = "action",
        epsilon_step_key: NestedKey = "epsilon_step",
    ) -> None:
        self.num_actions = positive_int("num_actions", num_actions, "PreviousAction")
        if in_key == out_key:
            raise ConfigError(
                f"PreviousAction: in_key and out_key are both {in_key!r}; the observation must stay as the env "
                "wrote it (offline calls recompute out_key from it): pass another out_key."
            )
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        self.action_key = action_key
        self.epsilon_step_key = epsilon_step_key

    # ------------------------------------------------------------------ specs
    def _out_spec(self, spec: TensorSpec) -> TensorSpec:
        if not spec.dtype.is_floating_point or len(spec.shape) == 0:
            raise ConfigError(
                f"PreviousAction: {self.in_key!r} must be float features [*B, F], got {spec.dtype} of shape "
                f"{list(spec.shape)}."
            )
        shape = (*spec.shape[:-1], spec.shape[-1] + self.num_actions)
        move = torch.zeros(*spec.shape[:-1], self.num_actions, dtype=spec.dtype, device=spec.device)
        if isinstance(spec, Bounded):
            low = torch.cat([spec.space.low, move], -1)
            high = torch.cat([spec.space.high, move + 1], -1)
            return Bounded(low=low, high=high, shape=shape, dtype=spec.dtype, device=spec.device)
        return Unbounded(shape=shape, dtype=spec.dtype, device=spec.device)

    def _add_spec(self, composite: Composite, source: Composite) -> Composite:
        spec = spec_entry(source, self.in_key, "PreviousAction", "the per-step observation features")
        composite[self.out_key] = self._out_spec(spec)
        return composite

    # ------------------------------------------------------------------ data
    def _observation(self, tensordict: TensorDictBase) -> torch.Tensor:
        return require(tensordict, self.in_key, "PreviousAction", "the per-step observation features")

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        observation = self._observation(tensordict_reset)
        fresh = torch.cat([observation, observation.new_zeros(*observation.shape[:-1], self.num_actions)], -1)
        tensordict_reset.set(self.out_key, keep_unreset(tensordict, self.out_key, fresh))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        previous = require(tensordict, self.out_key, "PreviousAction", ROOT_HINT)
        action = require(tensordict, self.action_key, "PreviousAction", "the action taken")
        observation = self._observation(next_tensordict)
        held = next_tensordict.get(self.epsilon_step_key, None)
        moved = torch.ones_like(action, dtype=torch.bool) if held is None else ~held.reshape(action.shape)
        if (moved & (action >= self.num_actions)).any():
            bad = action[moved & (action >= self.num_actions)].unique().tolist()
            raise ConfigError(
                f"PreviousAction: actions {bad} are not world moves (num_actions={self.num_actions}) and the step "
                f"has no {self.epsilon_step_key!r} flag saying the world was held; pass the world's number of "
                "moves, and put the transform after LDGBAProduct."
            )
        move = torch.nn.functional.one_hot(action.clamp(max=self.num_actions - 1), self.num_actions)
        move = torch.where(moved.unsqueeze(-1), move.to(observation.dtype), previous[..., -self.num_actions :])
        next_tensordict.set(self.out_key, torch.cat([observation, move], -1))
        return next_tensordict

    def __repr__(self) -> str:
        keys = f"in_key={self.in_key!r}, out_key={self.out_key!r}"
        return f"{type(self).__name__}(num_actions={self.num_actions}, {keys})"
