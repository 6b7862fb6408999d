"""The exact belief of an agent that sees observations and its automaton state, over the product of a PL-POMDP."""

from __future__ import annotations

import torch

from ..automata import LDGBA, LabelProjection, ProductTables, product_tables
from ..defaults import DEFAULT_REWARD, DEFAULT_REWARD_MODE
from ..envs import PLPOMDP
from ..errors import ConfigError, ProbabilityError

__all__ = ["MAX_PRODUCT_STATES", "BeliefFilter"]

#: Largest product ``S × Z`` the exact filter and bounds take: the solvers hold ``[Z, S, A, ...]`` tables and
#: per-belief ``[A, O, S]`` successor distributions, which stop fitting a CPU's memory and time well beyond this.
MAX_PRODUCT_STATES = 20_000


class BeliefFilter:
    """Exact Bayes filter over the product state ``(s, z)`` of a PL-POMDP and an LDGBA.

    What the agent of the product env knows, and so what the filter conditions on: its observations
    ``o`` (``"observation_index"``), its own actions and the extended automaton state ``z`` (``"q"``, and
    ``"visited"`` in frontier mode: the q history records both), never the state nor the label. A move
    ``a`` from ``(s, z)`` draws ``s' ~ T(s, a, ·)``, ``o ~ Ω(s', ·)`` (or ``Ω(s', a, ·)``), a label
    ``l ~ P_L(s', ·)`` and sets ``z' = next[z, l]``; so ``z'``, which the agent sees, also tells it about
    the label and through it about ``s'``. At reset ``s0 ~ initial``, ``o0 ~`` the reset observations and
    ``z0 = initial[l0]``. An ε-jump ``A + e`` holds the world (no new observation) and sets
    ``z' = eps[z, e]``. Labels are drawn afresh each step given the state (the PL-POMDP has no label
    memory), so ``(s, z)`` is the whole hidden state.

    Because ``z`` is observed, the belief over ``(s, z)`` is a point in ``z``: the filter keeps ``b [B, S]``
    (a distribution over world states) beside the known ``z [B]``. :meth:`product_belief` writes the full
    ``[B, S, Z]`` belief.

    Args:
        model: the world, a :class:`~torchrl_ltl.envs.PLPOMDP`.
        ldgba: the task automaton, or an LTL formula over the world's propositions.
        reward, reward_mode: the product's reward (see :func:`~torchrl_ltl.automata.product_tables`); the
            filter itself does not use the reward, the bounds built on it do.
        terminate_on_sink: whether entering the rejecting sink ends the episode (for the bounds).
        max_product_states: refuse products with more than this many ``S × Z`` states.

    Raises:
        ConfigError: a model that is not a PLPOMDP, a task of another type, a product larger than
            ``max_product_states`` (the message gives its size).

    Examples:
        A 1×2 world whose observation does not tell the cells apart, labelled ``a`` in cell 1: the
        automaton state after the first label tells the agent where it is.

        >>> import torch
        >>> from torchrl_ltl.envs import PLPOMDP
        >>> T = torch.eye(2)[:, None, :].expand(2, 1, 2)     # one action: stay
        >>> world = PLPOMDP(T, torch.ones(2, 1), {1: {("a",): 1.0}}, [0.5, 0.5], aps=("a",))
        >>> belief = BeliefFilter(world, "F a")
        >>> prob, b, o, z = belief.initial_beliefs()
        >>> prob.tolist(), b.tolist()
        ([0.5, 0.5], [[1.0, 0.0], [0.0, 1.0]])
    """

    def __init__(
        self,
        model: PLPOMDP,
        ldgba: LDGBA | str,
        *,
        reward: float = DEFAULT_REWARD,
        reward_mode: str = DEFAULT_REWARD_MODE,
        terminate_on_sink: bool = True,
        max_product_states: int = MAX_PRODUCT_STATES,
    ) -> None:
        if not isinstance(model, PLPOMDP):
            raise ConfigError(f"BeliefFilter: model must be a PLPOMDP, got {type(model).__name__}.")
        if isinstance(ldgba, str):
            ldgba = LDGBA.from_ltl(ldgba, aps=model.aps)
        if not isinstance(ldgba, LDGBA):
            raise ConfigError(f"BeliefFilter: the task must be an LDGBA or an LTL formula, got {type(ldgba).__name__}.")
        self.model, self.ldgba = model, ldgba
        self.tables: ProductTables = product_tables(ldgba, reward=reward, reward_mode=reward_mode)
        self.reward, self.reward_mode, self.terminate_on_sink = float(reward), reward_mode, terminate_on_sink
        S, A, Z = model.num_states, model.num_actions, self.tables.num_states
        if S * Z > max_product_states:
            raise ConfigError(
                f"BeliefFilter: the product has S × Z = {S} × {Z} = {S * Z} states, more than "
                f"max_product_states={max_product_states}; exact beliefs and bounds are out of reach at this size "
                "(raise max_product_states if memory allows, or use a smaller world or automaton)."
            )
        self.num_states, self.num_actions, self.num_z = S, A, Z
        self.num_eps = self.tables.eps.shape[1]
        self.num_observations = model.num_observations
        dtype = torch.float64
        self.transitions = model.transitions.to(dtype)  # [S, A, S]
        obs = model.observations.to(dtype)
        self.observations = obs if obs.dim() == 3 else obs[:, None, :].expand(S, A, -1).contiguous()  # [S, A, O]
        self.reset_observations = model.reset_observations().to(dtype)  # [S, O]
        self.initial = model.initial.to(dtype)

        values, probs = model.label_distribution()
        labels = LabelProjection(model.aps, ldgba.aps)(values)  # [S, K]
        probs = probs.to(dtype)
        t = self.tables
        nxt = t.next[:, labels]  # [Z, S, K]
        #: float64 [Z, S, Z]: P(z' | z, s'), the automaton's step on the label drawn in s'.
        self.z_step = torch.zeros(Z, S, Z, dtype=dtype).scatter_add_(2, nxt, probs.expand(Z, -1, -1).contiguous())
        #: float64 [S, Z]: P(z0 | s0).
        self.z_initial = torch.zeros(S, Z, dtype=dtype).scatter_add_(1, t.initial[labels], probs)
        #: float64 [Z, S]: expected automaton reward of landing in s' from z.
        self.label_reward = (t.reward.to(dtype)[:, labels] * probs).sum(-1)
        #: float64 [Z]: 1 where an episode goes on after entering z.
        self.alive = (~t.sink).to(dtype) if terminate_on_sink else torch.ones(Z, dtype=dtype)
        #: long [Z, E]: ε-successors (-1: none).
        self.eps = t.eps
        world = model.rewards
        world_reward = torch.zeros(S, A, dtype=dtype) if world is None else (self.transitions * world).sum(-1)
        #: float64 [Z, S, A]: expected reward of a move.
        self.move_reward = world_reward[None] + torch.einsum("sat,zt->zsa", self.transitions, self.label_reward)

    # ------------------------------------------------------------------ filter
    def initial_beliefs(self) -> tuple[torch.Tensor, ...]:
        """Every first percept ``(o0, z0)`` of positive probability and the belief it leaves.

        Returns:
            ``(prob [K], belief [K, S], observation [K], z [K])``.
        """
        joint = self.initial[:, None, None] * self.reset_observations[:, :, None] * self.z_initial[:, None, :]
        marginal = joint.sum(0)  # [O, Z]
        o, z = (marginal > 0).nonzero(as_tuple=True)
        belief = joint[:, o, z].T
        return marginal[o, z], belief / belief.sum(-1, keepdim=True), o, z

    def reset(self, observation: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """``[B, S]`` beliefs after the first percepts ``observation [B]`` and ``z [B]``."""
        joint = self.initial * self.reset_observations[:, observation].T * self.z_initial[:, z].T
        return self._normalise(joint, "the first observation and automaton state")

    def update(
        self,
        belief: torch.Tensor,
        z: torch.Tensor,
        action: torch.Tensor,
        observation: torch.Tensor,
        z_next: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One Bayes step: ``belief [B, S]`` at ``z [B]``, then ``action``, then ``observation`` and ``z_next``.

        ε-jumps (``action >= A``) keep the belief: the world is held.

        Returns:
            ``(belief [B, S], likelihood [B])``: the posterior and ``P(observation, z_next | belief, z, action)``.

        Raises:
            ProbabilityError: a percept the model gives probability 0 (the filter and the env disagree).
        """
        A = self.num_actions
        jump = action >= A
        move = action.clamp(max=A - 1)
        predicted = torch.einsum("bs,bst->bt", belief, self.transitions.permute(1, 0, 2)[move])
        joint = predicted * self.observations.permute(1, 2, 0)[move, observation] * self.z_step[z, :, z_next]
        likelihood = joint.sum(-1)
        if jump.any():
            e = (action - A).clamp(0, max(self.num_eps - 1, 0))
            target = self.eps[z, e] if self.num_eps else torch.full_like(z, -1)
            joint = torch.where(jump[:, None], belief, joint)
            likelihood = torch.where(jump, (target == z_next).to(likelihood.dtype), likelihood)
        return self._normalise(joint, "an observation and automaton state", likelihood), likelihood

    def _normalise(self, joint: torch.Tensor, what: str, likelihood: torch.Tensor | None = None) -> torch.Tensor:
        total = joint.sum(-1, keepdim=True) if likelihood is None else likelihood[:, None]
        if (total <= 0).any():
            row = int((total <= 0).nonzero()[0, 0])
            raise ProbabilityError(
                f"BeliefFilter: row {row} perceived {what} of probability 0 under the model; the env does not "
                "follow this filter's model (another world, automaton or reward mode?)."
            )
        return joint / total

    def product_belief(self, belief: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """``[B, S, Z]``: the belief over product states, all of its mass on the known ``z``."""
        out = belief.new_zeros(*belief.shape, self.num_z)
        out[torch.arange(len(z)), :, z] = belief
        return out

    def __repr__(self) -> str:
        return (
            f"BeliefFilter(S={self.num_states}, Z={self.num_z}, A={self.num_actions}, E={self.num_eps}, "
            f"O={self.num_observations})"
        )
