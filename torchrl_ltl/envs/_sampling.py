"""Sparse inverse-CDF tables: draw from many categorical rows with one uniform number per draw."""

from __future__ import annotations

import torch

__all__ = ["CategoricalTable", "WorldSampler"]


class CategoricalTable:
    """The rows of a probability table ``[R, n]``, kept as their support only, ready for vectorised draws.

    Each row is stored as the outcomes it can produce and their cumulative probabilities, ``K`` of each
    (``K`` the largest support of any row; shorter rows are padded). A draw for rows ``r`` with uniforms
    ``u`` in ``[0, 1)`` is outcome number ``#{k : cdf[r, k] <= u}`` of row ``r``: a few gathers of
    ``K`` numbers per draw whatever ``n`` is. The tables are stored transposed (``[K, R]``) so the
    comparison and the count run along contiguous memory; a row with a single outcome (``K == 1``) is
    one gather. Outcomes of probability 0 are never drawn. ``benchmarks/env_throughput.py`` compares
    this with ``torch.multinomial`` and with dense cumulative sums.

    Args:
        probs: ``[R, n]`` non-negative rows, each summing to 1 (validated by the caller).
        values: the outcome of each column of ``probs`` per row (long ``[R, n]``), for tables already in
            support form such as :meth:`PLPOMDP.label_distribution`; default ``0..n-1`` in every row.

    Examples:
        >>> import torch
        >>> table = CategoricalTable(torch.tensor([[0.0, 0.25, 0.75], [1.0, 0.0, 0.0]]))
        >>> table.width, table.support(0), table.support(1)
        (2, ([1, 2], [0.25, 0.75]), ([0], [1.0]))
        >>> table.sample(torch.tensor([0, 0, 1]), torch.tensor([0.1, 0.5, 0.99])).tolist()
        [1, 2, 0]
        >>> CategoricalTable(torch.tensor([[0.5, 0.5]]), values=torch.tensor([[4, 6]])).support(0)
        ([4, 6], [0.5, 0.5])
    """

    def __init__(self, probs: torch.Tensor, values: torch.Tensor | None = None) -> None:
        probs = probs.detach().to(torch.float64)
        if values is None:
            values = torch.arange(probs.shape[-1]).expand_as(probs)
        support = probs > 0
        width = max(int(support.sum(-1).max()), 1)
        # A stable sort puts each row's support first, in column order.
        order = torch.sort((~support).to(torch.int8), dim=-1, stable=True).indices[:, :width]
        real = torch.gather(support, 1, order)
        cdf = (torch.gather(probs, 1, order) * real).cumsum(-1)
        # Renormalise in float64 so the float32 table ends at exactly 1 and u < 1 always lands on the support.
        cdf = (cdf / cdf[:, -1:]).to(torch.float32)
        outcomes = torch.gather(values.long(), 1, order)
        last = (real.sum(-1, keepdim=True) - 1).clamp_min(0)
        outcomes = torch.where(real, outcomes, torch.gather(outcomes, 1, last))
        cdf = torch.where(real, cdf, torch.ones_like(cdf))
        self._num_rows = probs.shape[0]
        # The last column is always 1 > u: it never counts, so it is not stored.
        self._cdf = cdf[:, :-1].t().contiguous()
        self._values = outcomes.t().reshape(-1).contiguous()
        # One row of wide support (the initial distribution of a large world): a binary search finds the same
        # count #{k : cdf[k] <= u} in log K steps instead of comparing all K entries for every draw.
        self._search = self._cdf[:, 0].contiguous() if self._num_rows == 1 and self._cdf.shape[0] > 64 else None

    @property
    def width(self) -> int:
        """``K``, the largest number of outcomes any row can produce."""
        return self._cdf.shape[0] + 1

    def support(self, row: int) -> tuple[list[int], list[float]]:
        """The outcomes of ``row`` and their probabilities (float32 precision), for inspection."""
        outcomes = self._values[row :: self._num_rows].tolist()
        cdf = [0.0, *self._cdf[:, row].tolist(), 1.0]
        probs = [hi - lo for lo, hi in zip(cdf[:-1], cdf[1:], strict=True)]
        kept = [(v, p) for v, p in zip(outcomes, probs, strict=True) if p > 0]
        return [v for v, _ in kept], [p for _, p in kept]

    def to(self, device: torch.device | str) -> CategoricalTable:
        """Moves the tables to ``device`` (in place) and returns ``self``."""
        self._cdf = self._cdf.to(device)
        self._values = self._values.to(device)
        self._search = None if self._search is None else self._search.to(device)
        return self

    def sample(self, rows: torch.Tensor | None, uniform: torch.Tensor) -> torch.Tensor:
        """One outcome per entry of ``rows`` (long ``[N]``), driven by ``uniform`` (float ``[N]`` in ``[0, 1)``).

        A one-row table (an initial distribution) reads no row ids: ``rows`` may be None there.
        """
        if self._num_rows == 1:  # every draw reads the one row: compared as it is, no gather by row id
            if self._search is not None:
                return self._values.index_select(0, torch.searchsorted(self._search, uniform, right=True))
            if self._cdf.shape[0] == 0:
                return self._values.expand(uniform.shape[0]).clone()
            return self._values.index_select(0, torch.le(self._cdf, uniform).sum(0))
        if self._cdf.shape[0] == 0:
            return self._values.index_select(0, rows)
        slot = torch.le(self._cdf.index_select(1, rows), uniform).sum(0)
        return self._values.index_select(0, torch.add(rows, slot, alpha=self._num_rows))  # slot * R + row


class WorldSampler:
    """Draws of one :class:`~torchrl_ltl.envs.PLPOMDP` for a batch of rows: what the env and its adapters share.

    The tables are built from the model's dense tables, or straight from its
    :class:`~torchrl_ltl.envs.SparseTable` s when it is sparse (the same tables, bit for bit, for the same rows).

    Args:
        model: the world.
        device: where the tables live.

    Examples:
        >>> import torch
        >>> from torchrl_ltl.envs import paper_gridworld
        >>> sampler = WorldSampler(paper_gridworld("task"), "cpu")
        >>> state, observation, label = sampler.reset(torch.zeros(3, 2))  # u = 0: first outcome of each row
        >>> state.tolist(), observation.tolist(), label.tolist()
        ([0, 0], [0, 0], [0, 0])
    """

    def __init__(self, model, device: torch.device | str) -> None:
        self.num_states = model.num_states
        self.num_actions = model.num_actions
        self.observation_needs_action = model.observation_depends_on_action
        # A sparse model's rewards are per arrival ([S]); a dense model's are R(s, a, s') ([S * A * S]).
        self.reward_on_arrival = getattr(model, "is_sparse", False)
        if self.reward_on_arrival:
            self.transitions = CategoricalTable(*_support(model.sparse_transitions())).to(device)
            self.observations = CategoricalTable(*_support(model.sparse_observations())).to(device)
            if self.observation_needs_action:
                self.reset_observations = CategoricalTable(*_support(model.sparse_reset_observations())).to(device)
            else:
                self.reset_observations = self.observations
            rewards = model.arrival_rewards
        else:
            self.transitions = CategoricalTable(model.transitions.reshape(-1, model.num_states)).to(device)
            self.observations = CategoricalTable(model.observations.reshape(-1, model.num_observations)).to(device)
            self.reset_observations = CategoricalTable(model.reset_observations()).to(device)
            rewards = model.rewards
        label_values, label_probs = model.label_distribution()
        self.labels = CategoricalTable(label_probs, label_values).to(device)
        self.initial = CategoricalTable(model.initial.unsqueeze(0)).to(device)
        self.features = model.features.to(device)
        self.rewards = None if rewards is None else rewards.reshape(-1).to(torch.float32).to(device)

    def reset(self, uniform: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(s0, o, label)`` long ``[N]`` each, from ``uniform`` ``[3, N]``."""
        state = self.initial.sample(None, uniform[0])
        observation = self.reset_observations.sample(state, uniform[1])
        return state, observation, self.labels.sample(state, uniform[2])

    def step(
        self, state: torch.Tensor, action: torch.Tensor, uniform: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """``(s', o, label, reward)`` from ``state``, ``action`` (long ``[N]``) and ``uniform`` ``[3, N]``.

        ``reward`` is float ``[N]``, or ``None`` when the model has no reward of its own.
        """
        rows = torch.add(action, state, alpha=self.num_actions)  # s * A + a
        next_state = self.transitions.sample(rows, uniform[0])
        observation_rows = (
            torch.add(action, next_state, alpha=self.num_actions) if self.observation_needs_action else next_state
        )
        observation = self.observations.sample(observation_rows, uniform[1])
        label = self.labels.sample(next_state, uniform[2])
        reward = None
        if self.rewards is not None:
            flat = next_state if self.reward_on_arrival else rows * self.num_states + next_state
            reward = self.rewards.index_select(0, flat)
        return next_state, observation, label, reward


def _support(table) -> tuple[torch.Tensor, torch.Tensor]:
    """``(probs [R, K], values [R, K])`` of a :class:`~torchrl_ltl.envs.SparseTable`, as CategoricalTable takes them."""
    index, probs = table.flat()
    return probs, index
