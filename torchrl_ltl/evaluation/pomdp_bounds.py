"""Upper bounds on what an agent seeing observations and its automaton state can reach (QMDP, fast informed bound).

The product POMDP (world × LDGBA, see :class:`BeliefFilter`) has its automaton state observed, so it is a
mixed-observability POMDP: every value is a set of vectors over world states per automaton state
(:class:`BeliefValue`). Upper bounds: QMDP (the fully observable product's Q-values read at the belief) and
the tighter fast informed bound (Hauskrecht 2000), which lets each move see its next observation. Lower
bound: :func:`~torchrl_ltl.evaluation.point_based_lower_bound`, over beliefs from :func:`collect_beliefs`. All values
are discounted (``gamma``), the learner's training objective; the learner's score (undiscounted return over
a finite episode) is measured by running the bounds' policies (:class:`BeliefPolicy`).
"""

from __future__ import annotations

import torch
from tqdm import tqdm

from .._checks import check_gamma
from ..defaults import DEFAULT_GAMMA
from ..errors import ConfigError
from .belief import BeliefFilter
from .belief_value import BeliefValue
from .oracle import Oracle

__all__ = ["LookaheadValue", "collect_beliefs", "fast_informed_bound", "qmdp_bound"]


def _check_count(name: str, value: object, owner: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{owner}: {name}={value!r} must be an integer >= 1.")
    return value


def _product_oracle(belief: BeliefFilter, gamma: float) -> Oracle:
    """The fully observable oracle of the product ``belief`` filters over (same reward, mode and sink)."""
    return Oracle(
        belief.model,
        belief.ldgba,
        gamma=gamma,
        reward=belief.reward,
        reward_mode=belief.reward_mode,
        terminate_on_sink=belief.terminate_on_sink,
    )


def qmdp_bound(belief: BeliefFilter, gamma: float = DEFAULT_GAMMA, *, oracle: Oracle | None = None) -> BeliefValue:
    """QMDP: ``V(b, z) = max_a sum_s b(s) Q*(s, z, a)`` with the fully observable product's ``Q*``.

    An upper bound on the POMDP's optimal value at every belief (it assumes the state is revealed after one
    step). ``oracle`` reuses an :class:`Oracle` of the same world, task and reward.

    Examples:
        >>> from torchrl_ltl.envs import office_model
        >>> belief = BeliefFilter(office_model("one_direction"), "GF(Print & F(a | c)) & G !S")
        >>> qmdp = qmdp_bound(belief, 0.9)
        >>> oracle = Oracle(belief.model, belief.ldgba, gamma=0.9)
        >>> qmdp.initial_value(belief) <= oracle.initial_value() + 1e-4  # value iteration stops at 1e-6
        True
    """
    gamma = check_gamma(gamma, "qmdp_bound")
    if oracle is None:
        oracle = _product_oracle(belief, gamma)
    elif abs(oracle.gamma - gamma) > 0 or oracle.tables.num_states != belief.num_z:
        raise ConfigError(
            f"qmdp_bound: the oracle has gamma={oracle.gamma} and Z={oracle.tables.num_states}, the bound "
            f"gamma={gamma} and Z={belief.num_z}; build both for the same product."
        )
    return BeliefValue.from_q_vectors(oracle.q_values(), belief, gamma)


class _Sparse:
    """The product's tables in the sparse shapes the solvers gather from (few successors, observations, z')."""

    def __init__(self, belief: BeliefFilter) -> None:
        T, obs, step = belief.transitions, belief.observations, belief.z_step
        self.succ_p, self.succ = T.topk(int((T > 0).sum(-1).max()), dim=-1)  # [S, A, M]
        self.obs_p, self.obs = obs.topk(int((obs > 0).sum(-1).max()), dim=-1)  # [S, A, W]
        reach = step.sum(1) > 0  # [Z, Z']
        width = int(reach.sum(1).max())
        #: long [Z, K]: the automaton states reachable in one move from z (padded with the first one).
        self.reach = reach.to(torch.int8).topk(width, dim=1).indices
        #: float64 [Z, S, K]: P(reach[z, k] | z, s').
        self.step = step.gather(2, self.reach[:, None, :].expand(-1, belief.num_states, -1))
        self.step = torch.where(reach.gather(1, self.reach)[:, None, :], self.step, torch.zeros_like(self.step))
        self.transitions = T
        self.num_observations = obs.shape[-1]

    def branches(self, b: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Every (belief, move, o, z') of positive probability from beliefs ``b [P, S]`` at ``z [P]``.

        Returns:
            ``(point, move, observation, k, joint)``, one entry per branch; ``z' = reach[z[point], k]`` and
            ``joint [NB, S]`` is the unnormalised next belief (it sums to the branch's probability).
        """
        S, A = b.shape[1], self.transitions.shape[1]
        O, K = self.num_observations, self.reach.shape[1]
        predicted = torch.einsum("ps,sat->pat", b, self.transitions)  # [P, A, S']
        p, a, s = (predicted > 0).nonzero(as_tuple=True)
        weight = predicted[p, a, s][:, None, None] * self.obs_p[s, a][:, :, None] * self.step[z[p], s][:, None, :]
        o = self.obs[s, a][:, :, None].expand_as(weight)
        k = torch.arange(K).expand_as(weight)
        keep = weight > 0
        p, a, s = (x[:, None, None].expand_as(weight)[keep] for x in (p, a, s))
        o, k, weight = o[keep], k[keep], weight[keep]
        branches, inverse = torch.unique(((p * A + a) * O + o) * K + k, return_inverse=True)
        joint = torch.zeros(len(branches), S, dtype=torch.float64)
        joint.index_put_((inverse, s), weight, accumulate=True)
        bk, bo = branches % K, (branches // K) % O
        ba, bp = (branches // (K * O)) % A, branches // (K * O * A)
        return bp, ba, bo, bk, joint


def fast_informed_bound(
    belief: BeliefFilter,
    gamma: float = DEFAULT_GAMMA,
    *,
    tol: float = 1e-4,
    max_iter: int = 5_000,
    progress: bool = False,
) -> tuple[BeliefValue, dict[str, float]]:
    """The fast informed bound: one vector per ``(z, a)``, each move seeing its next observation.

    ``α_{z,a}(s) = r(s, z, a) + γ sum_{o, z'} max_{a'} sum_{s'} T(s, a, s') Ω(s', o) P(z' | z, s') α_{z', a'}(s')``
    (the episode ends after entering the sink when ``terminate_on_sink``); an ε-jump sees nothing new:
    ``α_{z, A+e}(s) = γ max_{a'} α_{eps[z, e], a'}(s)``. Iterated from the QMDP vectors, which bound it from
    above, so every sweep is itself an upper bound; it stops when the largest change is below ``tol``.

    Returns:
        ``(value, info)``: the bound and ``{"iterations", "residual"}``.

    Examples:
        >>> from torchrl_ltl.envs import office_model
        >>> belief = BeliefFilter(office_model("one_direction"), "GF(Print & F(a | c)) & G !S")
        >>> fib, info = fast_informed_bound(belief, 0.9)
        >>> fib.initial_value(belief) <= qmdp_bound(belief, 0.9).initial_value(belief) + 1e-9
        True
    """
    gamma = check_gamma(gamma, "fast_informed_bound")
    max_iter = _check_count("max_iter", max_iter, "fast_informed_bound")
    if not tol > 0:
        raise ConfigError(f"fast_informed_bound: tol={tol!r} must be > 0.")
    q = _product_oracle(belief, gamma).q_values()
    A, E = belief.num_actions, belief.num_eps
    sp = _Sparse(belief)
    a_ids = torch.arange(A)[None, :, None]
    obs_m = belief.observations[sp.succ, a_ids]  # [S, A, M, O]
    weight = sp.succ_p[None, ..., None] * sp.step[:, sp.succ] * belief.alive[sp.reach][:, None, None, None, :]
    has_jump = belief.eps >= 0  # [Z, E]
    target = belief.eps.clamp(min=0)
    alpha = q.permute(1, 2, 0).clone()  # [Z, A + E, S]
    # A missing ε-jump copies move 0's vector: it then never wins a max it should not.
    alpha[:, A:] = torch.where(has_jump[..., None], alpha[:, A:], alpha[:, :1])
    residual, it = float("inf"), 0
    bar = tqdm(total=max_iter, desc="fast informed bound", disable=not progress, leave=False)
    while it < max_iter:
        it += 1
        succ_alpha = alpha[sp.reach][..., sp.succ]  # [Z, K, N, S, A, M]
        joint = torch.einsum("zsamk,samo,zknsam->zsaokn", weight, obs_m, succ_alpha)
        moves = belief.move_reward + gamma * joint.amax(-1).sum((3, 4))  # [Z, S, A]
        new = torch.empty_like(alpha)
        new[:, :A] = moves.transpose(1, 2)
        if E:
            jumps = gamma * alpha.amax(1)[target]  # [Z, E, S]
            new[:, A:] = torch.where(has_jump[..., None], jumps, new[:, :1])
        residual = float((new - alpha).abs().max())
        alpha = new
        bar.update()
        if residual < tol:
            break
    bar.close()
    valid = torch.cat([torch.ones(belief.num_z, A, dtype=torch.bool), has_jump], 1)
    value = BeliefValue(
        [alpha[z, valid[z]] for z in range(belief.num_z)],
        [valid[z].nonzero().flatten() for z in range(belief.num_z)],
        num_actions=A,
        eps=belief.eps,
        gamma=gamma,
    )
    return value, {"iterations": it, "residual": residual}


def collect_beliefs(
    belief: BeliefFilter,
    value: BeliefValue,
    *,
    episodes: int,
    steps: int,
    explore: float = 0.2,
    max_points: int = 1_000,
    seed: int = 0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Beliefs met by ``episodes`` simulated episodes of ``steps`` moves, acting on ``value`` (a random move
    with probability ``explore``), deduplicated, at most ``max_points`` (the first percepts' beliefs always kept).

    The world, its observations, labels and automaton are sampled from the model's tables, all episodes at once.

    Returns:
        ``(beliefs [P, S], z [P])``.

    Examples:
        >>> from torchrl_ltl.envs import office_model
        >>> belief = BeliefFilter(office_model("one_direction"), "GF(Print & F(a | c)) & G !S")
        >>> b, z = collect_beliefs(belief, qmdp_bound(belief, 0.9), episodes=4, steps=20, max_points=50)
        >>> b.shape[1], len(b) <= 50, bool(torch.allclose(b.sum(-1), torch.ones(len(b), dtype=torch.float64)))
        (16, True, True)
    """
    owner = "collect_beliefs"
    episodes, steps = _check_count("episodes", episodes, owner), _check_count("steps", steps, owner)
    max_points = _check_count("max_points", max_points, owner)
    if not 0.0 <= explore <= 1.0:
        raise ConfigError(f"{owner}: explore={explore!r} must be a probability in [0, 1].")
    gen = torch.Generator().manual_seed(seed)
    model, t = belief.model, belief.tables
    values, probs = model.label_distribution()
    from ..automata import LabelProjection  # noqa: PLC0415 (kept beside its one use)

    labels = LabelProjection(model.aps, belief.ldgba.aps)(values)

    def draw(p: torch.Tensor) -> torch.Tensor:
        return torch.multinomial(p, 1, generator=gen).squeeze(-1)

    s = draw(belief.initial.expand(episodes, -1))
    o = draw(belief.reset_observations[s])
    z = t.initial[labels[s, draw(probs[s].to(torch.float64))]]
    b = belief.reset(o, z)
    alive = torch.ones(episodes, dtype=torch.bool)
    seen_b, seen_z = [belief.initial_beliefs()[1]], [belief.initial_beliefs()[3]]
    A = belief.num_actions
    for _ in range(steps):
        _, action = value.evaluate(b, z)
        random = torch.rand(episodes, generator=gen) < explore
        action = torch.where(random, torch.randint(A, (episodes,), generator=gen), action)
        jump = action >= A
        move = action.clamp(max=A - 1)
        s_next = draw(belief.transitions[s, move])
        o_next = draw(belief.observations[s_next, move])
        label = labels[s_next, draw(probs[s_next].to(torch.float64))]
        z_next = t.next[z, label]
        if belief.num_eps:
            z_next = torch.where(jump, belief.eps[z, (action - A).clamp(0, belief.num_eps - 1)], z_next)
        s_next, o_next = torch.where(jump, s, s_next), torch.where(jump, o, o_next)
        b, _ = belief.update(b, z, action, o_next, z_next)
        s, o, z = s_next, o_next, z_next
        if belief.terminate_on_sink:
            alive &= ~t.sink[z]
        seen_b.append(b[alive])
        seen_z.append(z[alive])
    points = torch.cat([torch.cat(seen_b), torch.cat(seen_z)[:, None].double()], 1)
    points = torch.unique((points * 1e9).round() / 1e9, dim=0)
    first = len(seen_b[0])
    if len(points) > max_points:
        initial = torch.cat([seen_b[0], seen_z[0][:, None].double()], 1)
        rest = points[torch.randperm(len(points), generator=gen)[: max(max_points - first, 0)]]
        points = torch.cat([initial, rest])
    b = points[:, :-1]
    return b / b.sum(-1, keepdim=True), points[:, -1].long()


class LookaheadValue:
    """Acts by one step of lookahead on a value: ``argmax_a r(b, a) + γ sum_{o, z'} P(o, z' | b, a) V(b', z')``.

    The greedy policy of a lower bound's vectors acts well only near the beliefs they were backed up at; the
    lookahead re-plans one step at every belief met. ε-jumps are scored ``γ V(b, eps[z, e])``. Its
    :meth:`evaluate` returns the lookahead value (a backup of ``value``) and action, so it drives a
    :class:`BeliefPolicy` like any :class:`BeliefValue`.

    Args:
        belief: the filter.
        value: the value looked ahead to.
        gamma: discount.

    Examples:
        >>> from torchrl_ltl.envs import office_model
        >>> belief = BeliefFilter(office_model("one_direction"), "GF(Print & F(a | c)) & G !S")
        >>> fib, _ = fast_informed_bound(belief, 0.9)
        >>> look = LookaheadValue(belief, fib, 0.9)   # an exact backup of an upper bound stays below it
        >>> look.initial_value(belief) <= fib.initial_value(belief) + 1e-6
        True
    """

    def __init__(self, belief: BeliefFilter, value: BeliefValue, gamma: float) -> None:
        self.belief, self.value, self.gamma = belief, value, check_gamma(gamma, "LookaheadValue")
        self._sparse = _Sparse(belief)

    def evaluate(self, b: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        belief, sp = self.belief, self._sparse
        A, E = belief.num_actions, belief.num_eps
        bp, ba, _, bk, joint = sp.branches(b, z)
        prob = joint.sum(-1)
        bz = sp.reach[z[bp], bk]
        future = self.value.evaluate(joint / prob[:, None], bz)[0] * prob * belief.alive[bz]
        q = torch.zeros(len(z) * A, dtype=torch.float64).index_add_(0, bp * A + ba, future).view(len(z), A)
        q = torch.einsum("ps,psa->pa", b, belief.move_reward[z]) + self.gamma * q
        if E:
            target = belief.eps[z]  # [B, E]
            jumps = torch.full((len(z), E), -torch.inf, dtype=torch.float64)
            for e in range(E):
                ok = target[:, e] >= 0
                if ok.any():
                    jumps[ok, e] = self.gamma * self.value.evaluate(b[ok], target[ok, e])[0]
            q = torch.cat([q, jumps], 1)
        best = q.max(-1)
        return best.values, best.indices

    def initial_value(self, belief: BeliefFilter) -> float:
        prob, b0, _, z0 = belief.initial_beliefs()
        return float((prob * self.evaluate(b0, z0)[0]).sum())
