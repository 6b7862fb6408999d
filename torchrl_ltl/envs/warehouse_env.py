"""WarehouseEnv: a batch of two-agent warehouses as one multi-agent TorchRL environment."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from .._checks import check_device, check_seed
from ..errors import ConfigError, ShapeError
from ._row_state import RowStateMixin
from ._sampling import CategoricalTable
from ._warehouse_rules import BOX_STATUSES, box_step, resolve_moves
from .warehouse import WAREHOUSE_MAX_STEPS, Warehouse

__all__ = ["WarehouseEnv"]

#: Group key of the per-agent entries (TorchRL's multi-agent convention).
AGENTS = "agents"


class _Rows:
    """What each row is now (per agent ``[N, 2]``, steps ``[N]``); a plain object, not module attributes."""

    __slots__ = ("cells", "observation", "label", "box", "steps")

    def __init__(self, cells, observation, label, box, steps) -> None:
        self.cells, self.observation, self.label, self.box, self.steps = cells, observation, label, box, steps


class WarehouseEnv(RowStateMixin, EnvBase):
    """``num_envs`` copies of the two-agent :class:`~torchrl_ltl.envs.Warehouse`, stepped by one tensor op each.

    Per step and row: each agent's move is sampled from its grid-world motion noise on the empty map
    (walls and packages block, ``stay`` is exact); then the moves are resolved with
    :func:`~torchrl_ltl.envs.resolve_moves` (agent 0 moves first: a move into the other agent's cell
    stays), so the agents never share a cell. Each agent then observes its new cell with the grid-world
    observation noise and perceives a label through :func:`~torchrl_ltl.envs.box_step`: ``a`` on a
    pick-up cell while a box is available to it (it picks the box up), ``b`` on a drop-off cell while it
    carries one (it delivers); once both delivered, new boxes await both. Reset puts agent 0 on the map's
    ``0`` cell and agent 1 on its ``1`` cell, boxes available to both.

    Keys (batch dim ``[N]`` first; per-agent entries under ``"agents"`` with the agent dim second):

    * input ``("agents", "action")``: long ``[N, 2]``, ``Categorical(5)``: up, down, right, left, stay.
    * input ``("agents", "hold")`` (state spec, optional; missing means all False): bool ``[N, 2]``. A held
      agent does not move (it blocks like a staying agent) and keeps its ``"observation"``,
      ``"observation_index"``, ``"label"`` and ``"state"``; it perceives no label, so its own box status
      does not change (a round can still end through its partner); its env reward is 0. The step counter
      advances unless both agents of the row are held. Rows left out by TorchRL's partial-step mask
      ``"_step"`` are held whole. ``("agents", "hold")`` is also an output, always False.
    * outputs under ``"agents"``: ``"observation"`` float ``[N, 2, F]`` (one-hot row ++ one-hot column of
      the observed cell; F = 16 on the 8×8 map), ``"observation_index"`` long ``[N, 2]``, ``"label"`` long
      ``[N, 2]`` (bitmask, bit ``i`` = ``aps[i]``), privileged ``"state"`` long ``[N, 2]`` (cell ids) and
      ``"box"`` long ``[N, 2]``
      (:data:`~torchrl_ltl.envs.BOX_STATUSES` ids: 0 available, 1 carried, 2 delivered this round; the two
      entries together are the joint env flags), ``"reward"`` float ``[N, 2, 1]`` (always 0: the world has
      no reward of its own; the task reward comes from each agent's automaton).
    * outputs at the root (shared): ``"done"``, ``"terminated"`` (always False), ``"truncated"`` bool
      ``[N, 1]`` (after ``max_steps`` steps).

    Partial resets (``"_reset"`` ``[N, 1]``) redraw only those rows, and the auto-resets of
    ``step_and_maybe_reset`` (collectors) write the fresh rows into the tensordict by index, leaving the other
    rows as they are (see :class:`~torchrl_ltl.envs.RowResetEnv`); both take the same draws.

    Args:
        num_envs: batch size ``N``.
        max_steps: episode length in steps (the paper's 300); ``None`` for no time limit.
        device: where the tensors live.
        seed: seed of the env's generator; ``None`` draws one from torch's global generator.
        world: the warehouse; default the paper's map, :class:`~torchrl_ltl.envs.Warehouse` ``()``.
        validate_actions: check every step that actions lie in ``0..4`` (one reduction over the batch).

    Examples:
        >>> import torch
        >>> from torchrl_ltl.envs import WarehouseEnv
        >>> env = WarehouseEnv(num_envs=3, seed=0)
        >>> td = env.reset()
        >>> td["agents", "observation"].shape, td["agents", "state"][0].tolist(), env.aps
        (torch.Size([3, 2, 16]), [37, 40], ('a', 'b'))
        >>> td["agents", "action"] = torch.tensor([[0, 4]] * 3)   # agent 0 up, agent 1 stays
        >>> out = env.step(td)["next"]
        >>> out["agents", "state"][:, 1].tolist(), out["done"].shape, out["agents", "reward"].shape
        ([40, 40, 40], torch.Size([3, 1]), torch.Size([3, 2, 1]))
    """

    num_agents = 2

    def __init__(
        self,
        num_envs: int = 1,
        max_steps: int | None = WAREHOUSE_MAX_STEPS,
        device: torch.device | str = "cpu",
        seed: int | None = None,
        *,
        world: Warehouse | None = None,
        validate_actions: bool = True,
    ) -> None:
        world = Warehouse() if world is None else world
        if not isinstance(world, Warehouse):
            raise ConfigError(f"world must be a Warehouse, got {type(world).__name__}.")
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs must be a positive int, got {num_envs!r}.")
        if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1):
            raise ConfigError(f"max_steps must be a positive int or None (no time limit), got {max_steps!r}.")
        super().__init__(device=check_device(device, "WarehouseEnv"), batch_size=torch.Size([num_envs]))
        self.world = world
        self.max_steps = max_steps
        self.validate_actions = validate_actions
        device = self.device
        model = world.model
        self._transitions = CategoricalTable(model.transitions.reshape(-1, model.num_states)).to(device)
        self._observations = CategoricalTable(model.observations).to(device)
        self._reset_observations = CategoricalTable(model.reset_observations()).to(device)
        self._features = model.features.to(device)
        self._cell_labels = world.cell_labels.to(device)
        self._starts = torch.tensor(world.starts, device=device)
        self._make_specs()
        pair = torch.zeros(num_envs, self.num_agents, dtype=torch.long, device=device)
        self._rows = _Rows(pair, pair, pair, pair, torch.zeros(num_envs, dtype=torch.long, device=device))
        self._rng = torch.Generator(device=device)
        self.set_seed(seed)

    # --- attributes ----------------------------------------------------------------------------------
    @property
    def model(self):
        """The per-agent :class:`~torchrl_ltl.envs.PLPOMDP` (one agent on the empty map, the spots' own labels)."""
        return self.world.model

    @property
    def aps(self) -> tuple[str, ...]:
        """``("a", "b")``; bit ``i`` of ``("agents", "label")`` is ``aps[i]``."""
        return self.world.aps

    @property
    def num_actions(self) -> int:
        """Actions per agent (5)."""
        return self.world.num_actions

    @property
    def num_states(self) -> int:
        """Cells per agent."""
        return self.world.num_states

    @property
    def num_envs(self) -> int:
        return self.batch_size[0]

    # --- specs ---------------------------------------------------------------------------------------
    def _make_specs(self) -> None:
        shape, device = self.batch_size, self.device
        group = (*shape, self.num_agents)
        features = self._features

        def flag() -> Categorical:
            return Categorical(2, shape=group, dtype=torch.bool, device=device)

        agents = Composite(
            observation=Bounded(
                low=features.min(0).values.expand(*group, -1),
                high=features.max(0).values.expand(*group, -1),
                shape=(*group, features.shape[-1]),
                dtype=torch.float32,
                device=device,
            ),
            observation_index=Categorical(self.model.num_observations, shape=group, device=device),
            label=Categorical(2 ** len(self.aps), shape=group, device=device),
            state=Categorical(self.num_states, shape=group, device=device),
            box=Categorical(len(BOX_STATUSES), shape=group, device=device),
            # An output too, always False, so a hold never lingers in batched envs' buffers (see PLPOMDPEnv).
            hold=flag(),
            shape=group,
            device=device,
        )
        self.full_observation_spec = Composite({AGENTS: agents}, shape=shape, device=device)
        self.full_state_spec = Composite({AGENTS: Composite(hold=flag(), shape=group)}, shape=shape, device=device)
        self.full_action_spec = Composite(
            {AGENTS: Composite(action=Categorical(self.num_actions, shape=group, device=device), shape=group)},
            shape=shape,
            device=device,
        )
        self.full_reward_spec = Composite(
            {AGENTS: Composite(reward=Unbounded(shape=(*group, 1), device=device), shape=group)},
            shape=shape,
            device=device,
        )
        self.full_done_spec = Composite(
            {key: Categorical(2, shape=(*shape, 1), dtype=torch.bool, device=device) for key in _DONE_KEYS},
            shape=shape,
            device=device,
        )

    # --- sampling ------------------------------------------------------------------------------------
    def _output(self, reward: torch.Tensor | None) -> TensorDict:
        rows, shape, device = self._rows, self.batch_size, self.device
        group = torch.Size([*shape, self.num_agents])
        if self.max_steps is None:
            truncated = torch.zeros((*shape, 1), dtype=torch.bool, device=device)
        else:
            truncated = (rows.steps >= self.max_steps).unsqueeze(-1)
        agents = {
            "observation": self._features.index_select(0, rows.observation.reshape(-1)).view(*group, -1),
            "observation_index": rows.observation,
            "label": rows.label,
            "state": rows.cells,
            "box": rows.box,
            "hold": torch.zeros(group, dtype=torch.bool, device=device),
        }
        if reward is not None:
            agents["reward"] = reward
        source = {
            AGENTS: TensorDict._new_unsafe(agents, batch_size=group, device=device, nested=False),
            "done": truncated.clone(),
            "terminated": torch.zeros_like(truncated),
            "truncated": truncated,
        }
        return TensorDict._new_unsafe(source, batch_size=shape, device=device, nested=False)

    def _checked_action(self, tensordict: TensorDictBase) -> torch.Tensor:
        action = tensordict.get((AGENTS, "action"))
        expected = (self.num_envs, self.num_agents)
        if tuple(action.shape) != expected:
            raise ShapeError(
                f"('agents', 'action') has shape {list(action.shape)}; it must be [num_envs, 2] = {list(expected)}, "
                f"one integer action per agent."
            )
        if action.is_floating_point() or action.dtype == torch.bool:
            raise ConfigError(f"('agents', 'action') must hold integer action ids, got {action.dtype}.")
        if self.validate_actions:
            low, high = torch.aminmax(action)
            if low.item() < 0 or high.item() >= self.num_actions:
                bad = action[(action < 0) | (action >= self.num_actions)][:5].tolist()
                raise ConfigError(
                    f"actions {bad} are out of range: each agent has {self.num_actions} actions "
                    f"{list(self.world.action_names)}, ids 0..{self.num_actions - 1}."
                )
        return action.long()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self._checked_action(tensordict)
        num_envs, num_agents = self.num_envs, self.num_agents
        hold = tensordict.get((AGENTS, "hold"), None)
        if hold is not None:
            hold = hold.reshape(num_envs, num_agents).bool()
        partial = tensordict.get("_step", None)
        if partial is not None:
            skipped = ~partial.reshape(num_envs, 1).bool()
            hold = skipped.expand(num_envs, num_agents) if hold is None else hold | skipped
        held = hold is not None and bool(hold.any())
        rows = self._rows
        uniform = torch.rand((2, num_envs * num_agents), generator=self._rng, device=self.device)
        flat = (rows.cells * self.num_actions + action).reshape(-1)
        targets = self._transitions.sample(flat, uniform[0]).view(num_envs, num_agents)
        if held:
            targets = torch.where(hold, rows.cells, targets)
        cells = resolve_moves(rows.cells, targets)
        observation = self._observations.sample(cells.reshape(-1), uniform[1]).view(num_envs, num_agents)
        cell_labels = self._cell_labels[cells]
        if held:
            cell_labels = cell_labels.masked_fill(hold, 0)
        label, box = box_step(rows.box, cell_labels)
        steps = rows.steps + 1
        if held:
            observation = torch.where(hold, rows.observation, observation)
            label = torch.where(hold, rows.label, label)
            steps = torch.where(hold.all(-1), rows.steps, steps)
        rows.cells, rows.observation, rows.label, rows.box, rows.steps = cells, observation, label, box, steps
        reward = torch.zeros((num_envs, num_agents, 1), dtype=torch.float32, device=self.device)
        return self._output(reward)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if kwargs:
            raise ConfigError(f"reset() got options {sorted(kwargs)} this env does not take; pass none.")
        num_envs = self.num_envs
        rows = self._rows
        cells, observation, label, box = self._fresh(self._draw_reset(), num_envs)
        steps = torch.zeros_like(rows.steps)
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is not None:
            reset = reset.reshape(num_envs)
            keep = reset.unsqueeze(-1)
            cells = torch.where(keep, cells, rows.cells)
            observation = torch.where(keep, observation, rows.observation)
            label = torch.where(keep, label, rows.label)
            box = torch.where(keep, box, rows.box)
            steps = torch.where(reset, steps, rows.steps)
        rows.cells, rows.observation, rows.label, rows.box, rows.steps = cells.clone(), observation, label, box, steps
        return self._output(None)

    def _draw_reset(self) -> torch.Tensor:
        """The uniforms of a reset, ``[N, 2]``: one per agent of every row, also on a partial reset, so that a
        partial reset and the row resets of :meth:`_reset_rows` take the same draws."""
        uniform = torch.rand(self.num_envs * self.num_agents, generator=self._rng, device=self.device)
        return uniform.view(self.num_envs, self.num_agents)

    def _fresh(self, uniform: torch.Tensor, count: int) -> tuple[torch.Tensor, ...]:
        """``(cells, observation, label, box)`` ``[count, 2]`` of ``count`` rows starting afresh."""
        cells = self._starts.expand(count, self.num_agents)
        observation = self._reset_observations.sample(cells.reshape(-1), uniform.reshape(-1)).view_as(cells)
        label, box = box_step(torch.zeros_like(cells), self._cell_labels[cells])
        return cells, observation, label, box

    def _reset_rows(self, index: torch.Tensor, merged: dict | None = None) -> TensorDict:
        """Resets the rows ``index`` (long ``[k]``, ascending) and returns their reset outputs, batch ``[k]``.

        The draws and values are those of ``reset()`` with ``"_reset"`` True on these rows; see
        :class:`~torchrl_ltl.envs.RowResetEnv`. ``merged`` receives the whole-batch per-agent entries the
        env now holds (see :func:`~torchrl_ltl.envs.reset_done_rows`).
        """
        cells, observation, label, box = self._fresh(self._draw_reset().index_select(0, index), index.numel())
        cells = cells.clone()
        rows = self._rows
        before = (rows.cells, rows.observation, rows.label, rows.box)
        # Out of place: these tensors are also entries of the tensordicts the env returned.
        rows.cells = rows.cells.index_copy(0, index, cells)
        rows.observation = rows.observation.index_copy(0, index, observation)
        rows.label = rows.label.index_copy(0, index, label)
        rows.box = rows.box.index_copy(0, index, box)
        rows.steps = rows.steps.index_fill(0, index, 0)
        if merged is not None:
            after = (rows.cells, rows.observation, rows.label, rows.box)
            for name, old, fresh, new in zip(_KEPT, before, (cells, observation, label, box), after, strict=True):
                merged[(AGENTS, name)] = (old, fresh, new)
        shape, device = index.shape, self.device
        group = torch.Size([*shape, self.num_agents])
        agents = {
            "observation": self._features.index_select(0, observation.reshape(-1)).view(*group, -1),
            "observation_index": observation,
            "label": label,
            "state": cells,
            "box": box,
            "hold": torch.zeros(group, dtype=torch.bool, device=device),
        }
        done = torch.zeros((*shape, 1), dtype=torch.bool, device=device)
        source = {
            AGENTS: TensorDict._new_unsafe(agents, batch_size=group, device=device, nested=False),
            "done": done,
            "terminated": done.clone(),
            "truncated": done.clone(),  # max_steps >= 1: a fresh row is never out of time
        }
        return TensorDict._new_unsafe(source, batch_size=shape, device=device, nested=False)

    def _set_seed(self, seed: int | None) -> None:
        check_seed(seed, "WarehouseEnv")
        if seed is None:
            seed = int(torch.randint(0, 2**62, ()).item())
        self._rng.manual_seed(int(seed))


_DONE_KEYS = ("done", "terminated", "truncated")
#: The per-agent outputs that are the env's own row state (cells, observation ids, labels, boxes).
_KEPT = ("state", "observation_index", "label", "box")
