"""A piecewise-linear value over beliefs: per automaton state, vectors over world states, each with an action."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from .belief import BeliefFilter

__all__ = ["BeliefValue"]


class BeliefValue:
    """``V(b, z) = max_n Γ_z[n] · b``, and the action of the maximising vector.

    Args:
        vectors: per extended automaton state ``z``, a float64 ``[N_z, S]`` tensor (``N_z >= 1``).
        actions: per ``z``, the long ``[N_z]`` action of each vector (moves ``0..A-1``, ε-jumps ``A + e``).
        num_actions: ``A``.
        eps: long ``[Z, E]`` ε-successors (``-1``: none).
        gamma: discount, used by ``jump_extension``.
        jump_extension: also offer, at ``z``, every ε-jump ``e`` with the vectors ``gamma * Γ_{eps[z, e]}``
            (the jump holds the world, so the belief is kept): point-based sets store move vectors only.

    Examples:
        >>> import torch
        >>> v = BeliefValue([torch.tensor([[1.0, 0.0], [0.0, 2.0]], dtype=torch.float64)], [torch.tensor([0, 1])],
        ...                 num_actions=2, eps=torch.empty(1, 0, dtype=torch.long), gamma=0.9)
        >>> value, action = v.evaluate(torch.tensor([[0.5, 0.5]], dtype=torch.float64), torch.tensor([0]))
        >>> value.tolist(), action.tolist()
        ([1.0], [1])
    """

    def __init__(
        self,
        vectors: Sequence[torch.Tensor],
        actions: Sequence[torch.Tensor],
        *,
        num_actions: int,
        eps: torch.Tensor,
        gamma: float,
        jump_extension: bool = False,
    ) -> None:
        self.vectors = [v.to(torch.float64) for v in vectors]
        self.actions = [a.long() for a in actions]
        self.num_actions, self.eps, self.gamma = num_actions, eps, float(gamma)
        self.jump_extension = jump_extension
        self._candidates: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}

    @classmethod
    def from_q_vectors(cls, q: torch.Tensor, belief: BeliefFilter, gamma: float) -> BeliefValue:
        """One vector per action from a ``[S, Z, A + E]`` table (``-inf`` marks a missing ε-jump)."""
        vectors, actions = [], []
        for z in range(q.shape[1]):
            valid = torch.isfinite(q[:, z]).all(0)
            vectors.append(q[:, z, valid].T.contiguous())
            actions.append(valid.nonzero().flatten())
        return cls(vectors, actions, num_actions=belief.num_actions, eps=belief.eps, gamma=gamma)

    @property
    def num_vectors(self) -> int:
        """Vectors over all automaton states."""
        return sum(len(v) for v in self.vectors)

    def candidates(self, z: int) -> tuple[torch.Tensor, torch.Tensor]:
        """``(vectors [M, S], actions [M])`` offered at ``z``, ε-jump extension included."""
        if z not in self._candidates:
            vectors, actions = [self.vectors[z]], [self.actions[z]]
            if self.jump_extension:
                for e, target in enumerate(self.eps[z].tolist()):
                    if target >= 0:
                        vectors.append(self.gamma * self.vectors[target])
                        actions.append(torch.full((len(self.vectors[target]),), self.num_actions + e))
            self._candidates[z] = (torch.cat(vectors), torch.cat(actions))
        return self._candidates[z]

    def evaluate(self, belief: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(value [B], action [B])`` at beliefs ``[B, S]`` in automaton states ``z [B]``."""
        value = belief.new_empty(len(z))
        action = torch.empty(len(z), dtype=torch.long)
        # One matmul per automaton state present (a handful), not a loop over the batch.
        for zz in torch.unique(z).tolist():
            sel = z == zz
            vectors, actions = self.candidates(zz)
            scores = belief[sel] @ vectors.T
            best = scores.max(-1)
            value[sel], action[sel] = best.values, actions[best.indices]
        return value, action

    def best_vectors(self, belief: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """``[B, S]``: the maximising vector at each belief (ε-jump extension included)."""
        out = torch.empty_like(belief)
        for zz in torch.unique(z).tolist():
            sel = z == zz
            vectors, _ = self.candidates(zz)
            out[sel] = vectors[(belief[sel] @ vectors.T).argmax(-1)]
        return out

    def initial_value(self, belief: BeliefFilter) -> float:
        """Expected value over the first percepts: ``sum_k P(o0, z0) V(b0, z0)``."""
        prob, b0, _, z0 = belief.initial_beliefs()
        return float((prob * self.evaluate(b0, z0)[0]).sum())

    def __repr__(self) -> str:
        return f"BeliefValue(Z={len(self.vectors)}, vectors={self.num_vectors}, jump_extension={self.jump_extension})"
