"""ObservationWindow: the last ``j + 1`` observations, kept in the tensordict, frozen on ε-steps."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Bounded, Composite, TensorSpec

from ..errors import ConfigError
from ._checks import ROOT_HINT, group_of, keep_unreset, positive_int, require, spec_entry
from ._state import TensorDictStateTransform

__all__ = ["PADDING_MODES", "ObservationWindow"]

#: ``"same"``: at reset every slot holds the first observation (as ``CatFrames``);
#: ``"constant"``: older slots hold ``padding_value``.
PADDING_MODES = ("same", "constant")


class ObservationWindow(TensorDictStateTransform):
    """A sliding window over the last ``size`` observations, oldest first: ``[*B, size, *obs_shape]``.

    The paper's ``o_t = (o_{t-j}, ..., o_t)`` with ``size = j + 1``. The window dim goes right after the
    batch dims of the tensordict that holds ``in_key``: ``"observation"`` ``[N, F]`` gives ``[N, size, F]``,
    a per-agent ``("agents", "observation")`` ``[N, 2, F]`` gives ``[N, 2, size, F]`` (the agent group's
    batch is ``[N, 2]``), and each agent's window freezes on its own ε-steps (``("agents", "epsilon_step")``
    by default). The window is part of the data (observation and state specs, root and ``("next", ...)``):
    each step reads the root window, drops its oldest slot and appends ``("next", in_key)``; DQN reads the
    next window straight from the replay buffer, and collectors' partial resets stay right. On rows where
    ``("next", epsilon_step_key)`` is True (an ε-jump of :class:`LDGBAProduct`: the world did not move)
    the window is left unchanged; a missing flag means every row moved. Put the window after the product
    in a ``Compose``.

    ``CatFrames`` is not used underneath: it keeps its window in module buffers (per env instance) and
    cannot skip ε-steps.

    Offline, calling the transform on a tensordict that holds the root window and ``("next", in_key)``
    (e.g. a replay-buffer sample stored without ``("next", out_key)``, to save memory) recomputes
    ``("next", out_key)``; on one without a root window it starts one, as a reset does.

    Args:
        size: window length ``j + 1`` (at least 1).
        in_key: the per-step observation, ``[*B, *obs_shape]``.
        out_key: the window.
        padding: ``"same"`` (default) or ``"constant"``.
        padding_value: the constant of ``padding="constant"`` (default 0.0).
        epsilon_step_key: the bool ``[*B]`` flag of steps on which the world was held; default
            ``"epsilon_step"`` in the group of ``in_key`` (``("agents", "epsilon_step")`` for
            ``("agents", "observation")``), where :class:`LDGBAProduct` on the same group writes it.

    Examples:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl_ltl.envs import PLPOMDPEnv, paper_gridworld
        >>> env = TransformedEnv(PLPOMDPEnv(paper_gridworld("goal"), num_envs=2, seed=0), ObservationWindow(3))
        >>> td = env.reset()
        >>> td["observation_window"].shape
        torch.Size([2, 3, 20])
        >>> bool((td["observation_window"] == td["observation"][:, None]).all())  # padding="same"
        True
        >>> td["action"] = torch.tensor([0, 1])
        >>> out = env.step(td)["next"]
        >>> bool((out["observation_window"][:, -1] == out["observation"]).all())
        True
        >>> bool((out["observation_window"][:, :2] == td["observation_window"][:, 1:]).all())
        True
    """

    def __init__(
        self,
        size: int,
        in_key: NestedKey = "observation",
        out_key: NestedKey = "observation_window",
        *,
        padding: str = "same",
        padding_value: float | None = None,
        epsilon_step_key: NestedKey | None = None,
    ) -> None:
        self.size = positive_int("size", size, "ObservationWindow")
        if padding not in PADDING_MODES:
            raise ConfigError(f"ObservationWindow: padding={padding!r} is not one of {list(PADDING_MODES)}.")
        if padding == "same" and padding_value is not None:
            raise ConfigError(
                f"ObservationWindow: padding_value={padding_value!r} is used only with padding='constant'; "
                "pass padding='constant' or drop padding_value."
            )
        if padding_value is None:
            padding_value = 0.0
        if isinstance(padding_value, bool) or not isinstance(padding_value, (int, float)):
            raise ConfigError(f"ObservationWindow: padding_value must be a number, got {padding_value!r}.")
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        self._group = group_of(in_key)
        if epsilon_step_key is None:
            epsilon_step_key = (*self._group, "epsilon_step") if self._group else "epsilon_step"
        self.padding = padding
        self.padding_value = float(padding_value)
        self.epsilon_step_key = epsilon_step_key

    # ------------------------------------------------------------------ specs
    def _window_spec(self, spec: TensorSpec, batch_dims: int) -> TensorSpec:
        shape = spec.shape
        window_shape = (*shape[:batch_dims], self.size, *shape[batch_dims:])
        if isinstance(spec, Bounded):
            low = spec.space.low.unsqueeze(batch_dims).expand(window_shape)
            high = spec.space.high.unsqueeze(batch_dims).expand(window_shape)
            if self.padding == "constant":
                low, high = low.clamp(max=self.padding_value), high.clamp(min=self.padding_value)
            return Bounded(low=low.clone(), high=high.clone(), shape=window_shape, dtype=spec.dtype, device=spec.device)
        return spec.clone().unsqueeze(batch_dims).expand(window_shape)

    def _add_spec(self, composite: Composite, source: Composite) -> Composite:
        spec = spec_entry(source, self.in_key, "ObservationWindow", "the per-step observation")
        holder = source[self._group] if self._group else source
        composite[self.out_key] = self._window_spec(spec, len(holder.shape))
        return composite

    # ------------------------------------------------------------------ data
    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        observation = require(tensordict_reset, self.in_key, "ObservationWindow", "the per-step observation")
        dim = self._batch_dims(tensordict_reset)
        window = observation.unsqueeze(dim).expand(*observation.shape[:dim], self.size, *observation.shape[dim:])
        if self.padding == "same":
            window = window.clone()
        else:
            window = torch.full_like(window, self.padding_value)
            window.select(dim, -1).copy_(observation)
        tensordict_reset.set(self.out_key, keep_unreset(tensordict, self.out_key, window))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        window = require(tensordict, self.out_key, "ObservationWindow", ROOT_HINT)
        observation = next_tensordict.get(self.in_key)
        dim = self._batch_dims(next_tensordict)
        shifted = torch.cat([window.narrow(dim, 1, self.size - 1), observation.unsqueeze(dim)], dim)
        held = next_tensordict.get(self.epsilon_step_key, None)
        if held is not None and held.any():
            held = held.reshape(*held.shape, *([1] * (window.dim() - held.dim())))
            shifted = torch.where(held, window, shifted)
        next_tensordict.set(self.out_key, shifted)
        return next_tensordict

    def _batch_dims(self, tensordict: TensorDictBase) -> int:
        """Where the window dim goes: after the batch dims of the tensordict holding ``in_key``."""
        return tensordict.get(self._group).batch_dims if self._group else tensordict.batch_dims

    def __repr__(self) -> str:
        return f"{type(self).__name__}(size={self.size}, in_key={self.in_key!r}, out_key={self.out_key!r})"
