"""PLPOMDPEnv: a batch of independent copies of a PL-POMDP as one TorchRL environment."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from .._checks import check_device, check_seed
from ..errors import ConfigError
from ._row_state import RowStateMixin
from ._sampling import WorldSampler
from .plpomdp import PLPOMDP

__all__ = ["PLPOMDPEnv"]


class _Rows:
    """What each row is now. A plain object: assigning tensors to an ``nn.Module`` (EnvBase) is slow."""

    __slots__ = ("state", "observation", "label", "steps")

    def __init__(self, state: torch.Tensor, observation: torch.Tensor, label: torch.Tensor, steps: torch.Tensor):
        self.state, self.observation, self.label, self.steps = state, observation, label, steps


class PLPOMDPEnv(RowStateMixin, EnvBase):
    """``num_envs`` independent copies of a :class:`~torchrl_ltl.envs.PLPOMDP`, stepped by one tensor op each.

    Per step and row: ``s' ~ T(s, a, ·)``, ``o ~ Ω(s', ·)`` (or ``Ω(s', a, ·)``), ``label ~ P_L(s', ·)``.
    At reset: ``s0 ~ initial``, ``o ~`` :meth:`PLPOMDP.reset_observations`, ``label ~ P_L(s0, ·)``.
    Each draw is one uniform number looked up in a sparse inverse-CDF table, for all rows at once.
    The env owns a ``torch.Generator``: the same ``seed`` gives the same episodes.

    Keys (all with batch dim ``[N]`` first):

    * input ``"action"``: long ``[N]``, ``Categorical(n=A)``.
    * input ``"hold"`` (state spec, optional; missing means all False): bool ``[N]``. A held row does not
      change at all — same state, ``"observation"``, ``"observation_index"``, ``"label"``, ``"state"``,
      step counter — gets reward 0 and is done only if it already was. The product uses it for ε-jumps.
      Rows left out by TorchRL's partial-step mask ``"_step"`` are held too. ``"hold"`` is also an output
      (observation spec), always False after reset and step, so a hold never carries over to the following
      step by accident (also under ``SerialEnv`` / ``ParallelEnv``).
    * outputs: ``"observation"`` float ``[N, F]`` (features of the observation), ``"observation_index"``
      long ``[N]``, ``"label"`` long ``[N]`` (bitmask, bit ``i`` = ``aps[i]``), ``"state"`` long ``[N]``
      (privileged: for evaluation only), ``"reward"`` float ``[N, 1]`` (the model's ``R(s, a, s')``, zeros
      if it has none), ``"done"``, ``"terminated"`` (always False: the world itself never ends),
      ``"truncated"`` bool ``[N, 1]`` (after ``max_steps`` moving steps).

    Partial resets (``"_reset"`` ``[N, 1]``) redraw only those rows (one uniform per draw and reset row, in
    row order), and the auto-resets of ``step_and_maybe_reset`` (collectors) write the fresh rows into the
    tensordict by index, leaving the other rows as they are (see :class:`~torchrl_ltl.envs.RowResetEnv`).

    Args:
        model: the world.
        num_envs: batch size ``N``.
        max_steps: episode length in moving (non-held) steps; ``None`` for no time limit.
        device: where the tensors live.
        seed: seed of the env's generator; ``None`` draws one from torch's global generator (so
            ``torch.manual_seed`` makes unseeded envs reproducible too).
        validate_actions: check every step that actions lie in ``0..A-1`` (one reduction over the batch).
            Out-of-range actions would otherwise read another state's row without any error.

    Examples:
        >>> import torch
        >>> from torchrl_ltl.envs import PLPOMDPEnv, paper_gridworld
        >>> env = PLPOMDPEnv(paper_gridworld("task"), num_envs=4, max_steps=600, seed=0)
        >>> td = env.reset()
        >>> td["observation"].shape, td["label"].dtype, env.aps
        (torch.Size([4, 20]), torch.int64, ('a', 'b', 'c'))
        >>> td["action"] = torch.tensor([0, 1, 2, 3])
        >>> td["hold"] = torch.tensor([True, False, False, False])
        >>> out = env.step(td)
        >>> bool((out["next", "state"][0] == td["state"][0]).item()), out["next", "reward"].shape
        (True, torch.Size([4, 1]))
    """

    def __init__(
        self,
        model: PLPOMDP,
        num_envs: int = 1,
        max_steps: int | None = None,
        device: torch.device | str = "cpu",
        seed: int | None = None,
        *,
        validate_actions: bool = True,
    ) -> None:
        if not isinstance(model, PLPOMDP):
            raise ConfigError(f"model must be a PLPOMDP, got {type(model).__name__}.")
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs must be a positive int, got {num_envs!r}.")
        if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1):
            raise ConfigError(f"max_steps must be a positive int or None (no time limit), got {max_steps!r}.")
        super().__init__(device=check_device(device, "PLPOMDPEnv"), batch_size=torch.Size([num_envs]))
        self.model = model
        self.max_steps = max_steps
        self.validate_actions = validate_actions
        device = self.device
        self._sampler = WorldSampler(model, device)
        self._make_specs()
        self._rows = _Rows(*(torch.zeros(num_envs, dtype=torch.long, device=device) for _ in range(4)))
        self._rng = torch.Generator(device=device)
        self.set_seed(seed)

    # --- attributes of the contract -----------------------------------------------------------------
    @property
    def aps(self) -> tuple[str, ...]:
        """Atomic proposition names; bit ``i`` of ``"label"`` is ``aps[i]``."""
        return self.model.aps

    @property
    def num_actions(self) -> int:
        """``A``, the number of the world's actions."""
        return self.model.num_actions

    @property
    def num_states(self) -> int:
        """``S``, the number of the world's states."""
        return self.model.num_states

    @property
    def num_envs(self) -> int:
        """``N``, the batch size."""
        return self.batch_size[0]

    # --- specs ---------------------------------------------------------------------------------------
    def _make_specs(self) -> None:
        model, shape, device = self.model, self.batch_size, self.device
        features = model.features
        self.observation_spec = Composite(
            observation=Bounded(
                low=features.min(0).values.expand(*shape, -1),
                high=features.max(0).values.expand(*shape, -1),
                shape=(*shape, model.num_features),
                dtype=torch.float32,
                device=device,
            ),
            observation_index=Categorical(model.num_observations, shape=shape, device=device),
            label=Categorical(2 ** len(model.aps), shape=shape, device=device),
            state=Categorical(model.num_states, shape=shape, device=device),
            shape=shape,
            device=device,
        )
        # "hold" is an input (state spec) and also an output, always False: batched envs (SerialEnv,
        # ParallelEnv) copy only observation keys back, and ParallelEnv's shared input buffer would otherwise
        # keep a stale True when the next step's input has no "hold".
        self.observation_spec["hold"] = Categorical(2, shape=shape, dtype=torch.bool, device=device)
        self.state_spec = Composite(
            hold=Categorical(2, shape=shape, dtype=torch.bool, device=device), shape=shape, device=device
        )
        self.action_spec = Categorical(model.num_actions, shape=shape, device=device)
        self.reward_spec = Unbounded(shape=(*shape, 1), dtype=torch.float32, device=device)
        self.done_spec = Composite(
            done=Categorical(2, shape=(*shape, 1), dtype=torch.bool, device=device),
            terminated=Categorical(2, shape=(*shape, 1), dtype=torch.bool, device=device),
            truncated=Categorical(2, shape=(*shape, 1), dtype=torch.bool, device=device),
            shape=shape,
            device=device,
        )

    # --- sampling ------------------------------------------------------------------------------------
    def _output(self, reward: torch.Tensor | None) -> TensorDict:
        rows, shape, device = self._rows, self.batch_size, self.device
        if self.max_steps is None:
            truncated = torch.zeros((*shape, 1), dtype=torch.bool, device=device)
        else:
            truncated = rows.steps.ge(self.max_steps).unsqueeze_(-1)
        source = {
            "observation": self._sampler.features.index_select(0, rows.observation),
            "observation_index": rows.observation,
            "label": rows.label,
            "state": rows.state,
            "hold": torch.zeros(shape, dtype=torch.bool, device=device),
            "done": truncated.clone(),
            "terminated": torch.zeros_like(truncated),
            "truncated": truncated,
        }
        if reward is not None:
            source["reward"] = reward
        return TensorDict._new_unsafe(source, batch_size=shape, device=device, nested=False)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        shape = self.batch_size
        action = tensordict.get("action")
        if action.dtype.is_floating_point or action.dtype == torch.bool or action.shape != shape:
            raise ConfigError(
                f"PLPOMDPEnv: the action must be an integer tensor of shape {list(shape)} (one action id "
                f"per env), got dtype {action.dtype} and shape {list(action.shape)}."
            )
        if self.validate_actions:
            low, high = torch.aminmax(action)
            if low.item() < 0 or high.item() >= self.num_actions:
                bad = action[(action < 0) | (action >= self.num_actions)][:5].tolist()
                raise ConfigError(
                    f"actions {bad} are out of range: this world has {self.num_actions} actions "
                    f"{list(self.model.action_names)}, ids 0..{self.num_actions - 1}."
                )
        hold = tensordict.get("hold", None)
        if hold is not None:
            if hold.shape != shape:
                hold = hold.reshape(shape)
            if hold.dtype != torch.bool:
                hold = hold.bool()
        partial = tensordict.get("_step", None)
        if partial is not None:
            partial = ~partial.reshape(shape)
            hold = partial if hold is None else hold | partial
        rows = self._rows
        uniform = torch.rand((3, shape[0]), generator=self._rng, device=self.device)
        state, observation, label, reward = self._sampler.step(rows.state, action, uniform)
        steps = rows.steps + 1
        if hold is not None and hold.any():
            state = torch.where(hold, rows.state, state)
            observation = torch.where(hold, rows.observation, observation)
            label = torch.where(hold, rows.label, label)
            steps = torch.where(hold, rows.steps, steps)
            if reward is not None:
                reward = reward.masked_fill(hold, 0.0)
        rows.state, rows.observation, rows.label, rows.steps = state, observation, label, steps
        # A world without rewards of its own pays 0: allocated at its final shape, no [N] tensor to reshape.
        reward = torch.zeros((*shape, 1), device=self.device) if reward is None else reward.unsqueeze(-1)
        return self._output(reward)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if kwargs:
            raise ConfigError(f"reset() got options {sorted(kwargs)} this env does not take; pass none.")
        reset = None if tensordict is None else tensordict.get("_reset", None)
        self._redraw(None if reset is None else reset.reshape(self.batch_size).nonzero().squeeze(-1))
        return self._output(None)

    def _redraw(self, index: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Starts the rows ``index`` (long ``[k]``, ascending; None: every row) afresh; their ``(s0, o, label)``.

        One uniform per draw and reset row, so a partial reset costs ``k`` draws, not ``N``.
        """
        rows = self._rows
        count = self.batch_size[0] if index is None else index.numel()
        uniform = torch.rand((3, count), generator=self._rng, device=self.device)
        state, observation, label = self._sampler.reset(uniform)
        if index is None:
            rows.state, rows.observation, rows.label = state, observation, label
            rows.steps = torch.zeros_like(rows.steps)
        else:
            # Out of place: these tensors are also entries of the tensordicts the env returned.
            rows.state = rows.state.index_copy(0, index, state)
            rows.observation = rows.observation.index_copy(0, index, observation)
            rows.label = rows.label.index_copy(0, index, label)
            rows.steps = rows.steps.index_fill(0, index, 0)
        return state, observation, label

    def _reset_rows(self, index: torch.Tensor, merged: dict | None = None) -> TensorDict:
        """Resets the rows ``index`` (long ``[k]``, ascending) and returns their reset outputs, batch ``[k]``.

        The draws are those of ``reset()`` with ``"_reset"`` True on these rows; see :class:`RowResetEnv`.
        ``merged`` receives the whole-batch ``state``, ``observation_index`` and ``label`` the env now holds
        (see :func:`~torchrl_ltl.envs.reset_done_rows`).
        """
        rows = self._rows
        before = {"state": rows.state, "observation_index": rows.observation, "label": rows.label}
        state, observation, label = self._redraw(index)
        if merged is not None:
            after = {"state": rows.state, "observation_index": rows.observation, "label": rows.label}
            fresh = {"state": state, "observation_index": observation, "label": label}
            merged.update({key: (before[key], fresh[key], after[key]) for key in before})
        shape, device = index.shape, self.device
        done = torch.zeros((*shape, 1), dtype=torch.bool, device=device)
        source = {
            "observation": self._sampler.features.index_select(0, observation),
            "observation_index": observation,
            "label": label,
            "state": state,
            "hold": torch.zeros(shape, dtype=torch.bool, device=device),
            "done": done,
            "terminated": done.clone(),
            "truncated": done.clone(),  # max_steps >= 1: a fresh row is never out of time
        }
        return TensorDict._new_unsafe(source, batch_size=shape, device=device, nested=False)

    def _set_seed(self, seed: int | None) -> None:
        check_seed(seed, "PLPOMDPEnv")
        if seed is None:
            seed = int(torch.randint(0, 2**62, ()).item())
        self._rng.manual_seed(int(seed))
