"""A lower bound on what an agent seeing observations and its automaton state can reach: point-based value iteration.

Every vector is the discounted value of a conditional plan (a move, then one successor plan per next
percept), so ``max_n Γ_z[n] · b`` bounds the optimal value from below at every belief, after any number of
sweeps (Pineau, Gordon and Thrun 2003, on the mixed-observability product of :class:`BeliefFilter`).
"""

from __future__ import annotations

import torch
from tqdm import tqdm

from .._checks import check_gamma
from ..defaults import DEFAULT_GAMMA
from ..errors import ConfigError
from .belief import BeliefFilter
from .belief_value import BeliefValue
from .pomdp_bounds import _check_count, _Sparse

__all__ = ["point_based_lower_bound"]


class _Plans:
    """The vectors of the points and the plans behind them, indexed globally.

    Row ``z < Z`` of :attr:`table` is the floor vector of automaton state ``z`` (a bound on any plan); row
    ``Z + p`` is point ``p``'s vector. The candidates at ``z`` are its floor, the vectors of the points at
    ``z`` and, for each ε-jump ``e``, ``gamma`` times the candidates of ``eps[z, e]`` (the jump holds the world).
    """

    def __init__(self, belief: BeliefFilter, z: torch.Tensor, floor: float, gamma: float) -> None:
        Z, S = belief.num_z, belief.num_states
        self.num_z, self.z = Z, z
        self.table = torch.full((Z + len(z), S), floor, dtype=torch.float64)
        self.actions = torch.zeros(Z + len(z), dtype=torch.long)
        own = [torch.cat([torch.tensor([zz]), Z + (z == zz).nonzero().flatten()]) for zz in range(Z)]
        self.own = [len(rows) for rows in own]
        self.index, self.scale = [], []
        for zz in range(Z):
            index, scale = [own[zz]], [torch.ones(len(own[zz]), dtype=torch.float64)]
            for target in belief.eps[zz].tolist():
                if target >= 0:
                    index.append(own[target])
                    scale.append(torch.full((len(own[target]),), gamma, dtype=torch.float64))
            self.index.append(torch.cat(index))
            self.scale.append(torch.cat(scale))

    def best(
        self, belief: torch.Tensor, zz: int, own_only: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """At beliefs ``[B, S]`` of automaton state ``zz``: ``(value [B], global row [B], scale [B])``.

        ``own_only`` leaves out the ε-jump candidates (for a vector that must act from ``zz`` itself).
        """
        n = self.own[zz] if own_only else len(self.index[zz])
        index, scale = self.index[zz][:n], self.scale[zz][:n]
        vectors = scale[:, None] * self.table[index]
        score = belief @ vectors.T
        top = score.max(-1)
        return top.values, index[top.indices], scale[top.indices]

    def value(self, belief: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        out = belief.new_empty(len(z))
        for zz in torch.unique(z).tolist():
            sel = z == zz
            out[sel] = self.best(belief[sel], zz)[0]
        return out

    def to_value(self, belief: BeliefFilter, gamma: float) -> BeliefValue:
        """The vectors as a :class:`BeliefValue` (duplicates dropped), ε-jumps offered by its jump extension."""
        vectors, actions = [], []
        for zz in range(self.num_z):
            rows = torch.cat([torch.tensor([zz]), self.num_z + (self.z == zz).nonzero().flatten()])
            unique, inverse = torch.unique(self.table[rows], dim=0, return_inverse=True)
            first = torch.full((len(unique),), len(rows), dtype=torch.long)
            first = first.scatter_reduce(0, inverse, torch.arange(len(rows)), "amin")
            vectors.append(unique)
            actions.append(self.actions[rows][first])
        return BeliefValue(
            vectors, actions, num_actions=belief.num_actions, eps=belief.eps, gamma=gamma, jump_extension=True
        )


class _Backup:
    """One point-based backup of a chunk of points, and the plan it picked, for cheap re-evaluation."""

    def __init__(
        self, belief: BeliefFilter, sp: _Sparse, plans: _Plans, b: torch.Tensor, z: torch.Tensor, gamma: float
    ) -> None:
        P, S = b.shape
        A = belief.num_actions
        bp, ba, bo, bk, joint = sp.branches(b, z)
        bz = sp.reach[z[bp], bk]
        # The successor plan of each branch: the best at its next belief. A percept b never meets keeps the
        # floor (a bound on any plan), so every vector stays a plan's value.
        row = bz.clone()  # the floor rows are 0..Z-1
        scale = torch.where(belief.alive[bz] > 0, 1.0, 0.0).double()
        for zz in torch.unique(bz).tolist():
            if belief.alive[zz] == 0:
                continue
            sel = bz == zz
            _, row[sel], scale[sel] = plans.best(joint[sel], zz)
        # sum_k P(z'_k | z, s') floor(z'_k) over all next percepts, then the branches' corrections on top.
        floor = plans.table[: plans.num_z] * belief.alive[:, None]  # [Z, S]
        self.floor_sum = (sp.step * floor[sp.reach].transpose(1, 2)).sum(-1)[z]  # [P, S']
        self.factor = belief.observations[:, ba, bo].T * sp.step[z[bp], :, bk]  # [NB, S']
        self.bp, self.ba, self.floor_of = bp, ba, floor[bz]
        self.row, self.scale = row, scale
        self.b, self.z, self.gamma, self.num_actions = b, z, gamma, A
        g = self._plan_values(plans.table, torch.arange(A).expand(P, A), belief)
        self.action = torch.einsum("ps,pas->pa", b, g).argmax(-1)
        self.vector = g[torch.arange(P), self.action]
        chosen = self.ba == self.action[self.bp]
        self.bp, self.ba, self.factor, self.floor_of = (
            bp[chosen],
            ba[chosen],
            self.factor[chosen],
            self.floor_of[chosen],
        )
        self.row, self.scale = row[chosen], scale[chosen]

    def _plan_values(self, table: torch.Tensor, actions: torch.Tensor, belief: BeliefFilter) -> torch.Tensor:
        """``[P, n, S]``: values of the plans "take ``actions[p, j]``, then each branch's successor row"."""
        P, n = actions.shape
        S = belief.num_states
        successor = self.scale[:, None] * table[self.row]
        correction = self.factor * (successor - self.floor_of)
        future = self.floor_sum[:, None, :].expand(P, self.num_actions, S).reshape(P * self.num_actions, S).clone()
        future.index_add_(0, self.bp * self.num_actions + self.ba, correction)
        future = future.view(P, self.num_actions, S).gather(1, actions[..., None].expand(-1, -1, S))  # [P, n, S']
        moves = belief.transitions.permute(1, 0, 2)[actions]  # [P, n, S, S']
        reward = belief.move_reward[self.z].permute(0, 2, 1).gather(1, actions[..., None].expand(-1, -1, S))
        return reward + self.gamma * torch.einsum("pnst,pnt->pns", moves, future)

    def evaluate(self, table: torch.Tensor, belief: BeliefFilter) -> torch.Tensor:
        """``[P, S]``: the chosen plans' values with the successor rows of ``table``."""
        return self._plan_values(table, self.action[:, None], belief)[:, 0]


def point_based_lower_bound(
    belief: BeliefFilter,
    beliefs: torch.Tensor,
    z: torch.Tensor,
    gamma: float = DEFAULT_GAMMA,
    *,
    iterations: int = 200,
    evaluation_sweeps: int = 10,
    tol: float = 1e-4,
    chunk: int = 256,
    progress: bool = False,
) -> tuple[BeliefValue, dict[str, float]]:
    """Point-based value iteration (PBVI) over the belief points ``beliefs [P, S]`` at ``z [P]``.

    Each point holds one vector, starting from the floor ``min(0, r_min) / (1 - γ)`` (no plan does worse).
    An iteration backs every point up (all at once, in chunks of ``chunk``): the best move, with the best
    candidate vector after each next percept; a point keeps its old vector where the backup is no better.
    Then ``evaluation_sweeps`` sweeps re-evaluate the plans just picked with the successors' current vectors
    (each sweep gives again values of plans, one move longer, at the cost of a gather: with ``γ`` near 1 a
    plain backup per sweep needs hundreds of argmax passes to see the long horizon). It stops after
    ``iterations`` iterations or when no point's value rises by ``tol``.

    Returns:
        ``(value, info)``: the bound (offering ε-jumps by the jump extension of :class:`BeliefValue`) and
        ``{"iterations", "residual", "points", "vectors"}``.

    Examples:
        >>> from torchrl_ltl.envs import office_model
        >>> from torchrl_ltl.evaluation import BeliefFilter, collect_beliefs, qmdp_bound
        >>> belief = BeliefFilter(office_model("four_direction"), "GF(Print & F(a | c)) & G !S")
        >>> b, z = collect_beliefs(belief, qmdp_bound(belief, 0.9), episodes=4, steps=20)
        >>> low, info = point_based_lower_bound(belief, b, z, 0.9, iterations=20)
        >>> low.initial_value(belief) <= qmdp_bound(belief, 0.9).initial_value(belief) + 1e-9
        True
    """
    owner = "point_based_lower_bound"
    gamma = check_gamma(gamma, owner)
    iterations, chunk = _check_count("iterations", iterations, owner), _check_count("chunk", chunk, owner)
    if isinstance(evaluation_sweeps, bool) or not isinstance(evaluation_sweeps, int) or evaluation_sweeps < 0:
        raise ConfigError(f"{owner}: evaluation_sweeps={evaluation_sweeps!r} must be an integer >= 0.")
    if beliefs.dim() != 2 or beliefs.shape[1] != belief.num_states or z.shape != beliefs.shape[:1]:
        raise ConfigError(
            f"{owner}: beliefs must be [P, S={belief.num_states}] with z [P], got {list(beliefs.shape)} and "
            f"{list(z.shape)}."
        )
    beliefs = beliefs.to(torch.float64)
    Z = belief.num_z
    floor = min(0.0, float(belief.move_reward.min())) / (1.0 - gamma)
    plans = _Plans(belief, z, floor, gamma)
    sp = _Sparse(belief)
    starts = range(0, len(beliefs), chunk)
    residual, it = float("inf"), 0
    old = plans.value(beliefs, z)
    bar = tqdm(total=iterations, desc="point-based backups", disable=not progress, leave=False)
    while it < iterations:
        it += 1
        backups = [_Backup(belief, sp, plans, beliefs[i : i + chunk], z[i : i + chunk], gamma) for i in starts]
        vector = torch.cat([bk.vector for bk in backups])
        improved = (beliefs * vector).sum(-1) >= old
        plans.table[Z:][improved] = vector[improved]
        plans.actions[Z:][improved] = torch.cat([bk.action for bk in backups])[improved]
        for _ in range(evaluation_sweeps):
            swept = torch.cat([bk.evaluate(plans.table, belief) for bk in backups])
            better = improved & ((beliefs * swept).sum(-1) >= (beliefs * plans.table[Z:]).sum(-1))
            plans.table[Z:][better] = swept[better]
        # A point whose backup was no better takes the best candidate it had (another plan's value).
        stale = ~improved
        if stale.any():
            for zz in torch.unique(z[stale]).tolist():
                sel = stale & (z == zz)
                _, row, _ = plans.best(beliefs[sel], zz, own_only=True)
                plans.table[Z:][sel] = plans.table[row]
                plans.actions[Z:][sel] = plans.actions[row]
        new = plans.value(beliefs, z)
        residual = float((new - old).abs().max())
        old = new
        bar.update()
        if residual < tol:
            break
    bar.close()
    value = plans.to_value(belief, gamma)
    return value, {"iterations": it, "residual": residual, "points": len(beliefs), "vectors": value.num_vectors}
