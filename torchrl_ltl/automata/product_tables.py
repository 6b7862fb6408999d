"""The automaton side of the product as lookup tables, one per reward mode.

The product transform and the oracle both read these tables, so training, evaluation and the exact
optimum share one definition of the automaton step and its reward.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ..defaults import DEFAULT_REWARD, DEFAULT_REWARD_MODE
from ..errors import ConfigError
from .ldgba import LDGBA

__all__ = ["REWARD_MODES", "ProductTables", "extended_state", "product_tables"]

#: ``accepting``: reward on every accepting transition (the paper's product reward);
#: ``redesign``: only when the accepting transition also changes q (the paper's reward redesign);
#: ``frontier``: only for acceptance sets not yet visited in the current round (accepting frontier of the
#: E-LDGBA of Cai et al.; the round restarts without the sets of the transition that closed it).
REWARD_MODES = ("accepting", "redesign", "frontier")


def extended_state(q: torch.Tensor, visited: torch.Tensor | None, num_visited: int) -> torch.Tensor:
    """The extended state ``z = q * num_visited + visited`` that :class:`ProductTables` index.

    Args:
        q: automaton states (long, any shape).
        visited: visited-sets bitmasks of the same shape; read only when ``num_visited > 1`` (may be ``None``
            otherwise).
        num_visited: ``ProductTables.num_visited`` (``2**num_sets`` in frontier mode, else 1).

    Examples:
        >>> import torch
        >>> extended_state(torch.tensor([0, 2]), torch.tensor([1, 3]), 4)
        tensor([ 1, 11])
        >>> extended_state(torch.tensor([0, 2]), None, 1)
        tensor([0, 2])
    """
    if num_visited == 1:
        return q
    if visited is None:
        raise ConfigError(
            f"extended_state: num_visited={num_visited} (frontier mode) needs the visited-sets bitmask; pass visited."
        )
    return q * num_visited + visited


@dataclass(frozen=True)
class ProductTables:
    """Automaton tables over extended states ``z = q * num_visited + visited``.

    ``visited`` is the bitmask of acceptance sets seen in the current round (frontier mode); in the other
    modes ``num_visited == 1`` and ``z == q``. ``L`` is ``2**len(ldgba.aps)``.

    Attributes:
        next: long ``[Z, L]``, extended successor after reading a label.
        reward: float ``[Z, L]``, automaton reward of that transition.
        accepting: bool ``[Z, L]``, whether the transition carries an acceptance mark.
        eps: long ``[Z, E]``, extended ε-successor (``-1`` where q has no such jump); visited is kept.
        sink: bool ``[Z]``, whether q is the rejecting sink.
        initial: long ``[L]``, extended state after reading the first label (visited = 0).
        num_visited: ``2**num_sets`` in frontier mode, else 1.
    """

    next: torch.Tensor
    reward: torch.Tensor
    accepting: torch.Tensor
    eps: torch.Tensor
    sink: torch.Tensor
    initial: torch.Tensor
    num_visited: int

    @property
    def num_states(self) -> int:
        return int(self.next.shape[0])

    def q_of(self, z: torch.Tensor) -> torch.Tensor:
        """Automaton state of an extended state."""
        return torch.div(z, self.num_visited, rounding_mode="floor")

    def visited_of(self, z: torch.Tensor) -> torch.Tensor:
        """Visited-sets bitmask of an extended state."""
        return z % self.num_visited

    def z_of(self, q: torch.Tensor, visited: torch.Tensor | None) -> torch.Tensor:
        """Extended state of an automaton state and visited-sets bitmask (:func:`extended_state`)."""
        return extended_state(q, visited, self.num_visited)


def product_tables(
    ldgba: LDGBA, *, reward: float = DEFAULT_REWARD, reward_mode: str = DEFAULT_REWARD_MODE
) -> ProductTables:
    """Build the tables of :class:`ProductTables` for an automaton and a reward mode.

    Args:
        ldgba: the automaton.
        reward: reward of a rewarded transition.
        reward_mode: one of :data:`REWARD_MODES`. ``frontier`` is the default because translated automata
            keep generalized acceptance: ``GF(a & F b)`` is one state with a set for ``a`` and one for ``b``,
            where ``accepting`` would pay for standing on ``a`` forever. With one acceptance set the two
            modes coincide, and the tables are the plain ``accepting`` ones (``num_visited == 1``).

    Examples:
        >>> from torchrl_ltl.automata import LDGBA
        >>> gf_a_gf_b = LDGBA(["a", "b"], [[0, 0, 0, 0]], [[0, 1, 2, 3]], num_sets=2)
        >>> t = product_tables(gf_a_gf_b, reward=1.0, reward_mode="frontier")
        >>> t.num_visited, t.next.shape
        (4, torch.Size([4, 4]))
        >>> z = t.next[0, 0b01]          # read {a}: visited = {set 0}
        >>> t.reward[0, 0b01].item(), t.reward[z, 0b01].item(), t.reward[z, 0b10].item()
        (1.0, 0.0, 1.0)
    """
    if reward_mode not in REWARD_MODES:
        raise ConfigError(f"reward_mode={reward_mode!r} is not one of {list(REWARD_MODES)}.")
    tensors = ldgba.to_tensors()
    delta, marks, eps = tensors.delta, tensors.marks, tensors.eps
    num_q, num_labels = delta.shape
    q_ids = torch.arange(num_q)
    sink = torch.zeros(num_q, dtype=torch.bool)
    if ldgba.sink is not None:
        sink[ldgba.sink] = True
    accepting = marks != 0

    if reward_mode != "frontier" or ldgba.num_sets == 1:
        rewarded = accepting & (delta != q_ids[:, None]) if reward_mode == "redesign" else accepting
        return ProductTables(
            next=delta,
            reward=rewarded.to(torch.get_default_dtype()) * reward,
            accepting=accepting,
            eps=eps,
            sink=sink,
            initial=delta[ldgba.initial].clone(),
            num_visited=1,
        )

    num_v = 2**ldgba.num_sets
    full = num_v - 1
    visited = torch.arange(num_v)
    # [Q, V, L]: new marks this round. Once every set was seen the round restarts with the sets of the
    # closing transition already counted (E-LDGBA's T = F \ F_j), so standing still on the letter that
    # closed a round does not pay again; a transition in every set restarts from scratch.
    seen = visited[None, :, None] | marks[:, None, :]
    fresh = (marks[:, None, :] & ~visited[None, :, None]) != 0
    closing = marks[:, None, :].expand_as(seen)
    restart = torch.where(closing == full, torch.zeros_like(seen), closing)
    seen = torch.where(seen == full, restart, seen)
    nxt = delta[:, None, :] * num_v + seen
    eps_z = torch.where(eps[:, None, :] >= 0, eps[:, None, :] * num_v + visited[None, :, None], -1)
    return ProductTables(
        next=nxt.reshape(num_q * num_v, num_labels),
        reward=fresh.to(torch.get_default_dtype()).reshape(num_q * num_v, num_labels) * reward,
        accepting=accepting[:, None, :].expand(num_q, num_v, num_labels).reshape(num_q * num_v, num_labels),
        eps=eps_z.reshape(num_q * num_v, -1),
        sink=sink.repeat_interleave(num_v),
        initial=delta[ldgba.initial] * num_v,
        num_visited=num_v,
    )
