"""Potential-based shaping of the learner's targets by the automaton's distance to its next reward."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from ..automata import LDGBA, LabelProjection, ProductTables, extended_state, product_tables
from ..envs import PLPOMDP
from ..errors import ConfigError

__all__ = ["AutomatonShaping", "automaton_potential", "make_automaton_shaping"]


def automaton_potential(tables: ProductTables, scale: float, labels: torch.Tensor | None = None) -> torch.Tensor:
    """``Φ(z) = scale * (D + 1 - d(z))``: ``d(z)`` automaton steps (label moves or ε-jumps) from ``z`` to its
    next rewarded transition, ``D`` the largest finite one; ``Φ = 0`` where no reward is reachable (the
    rejecting sink). Float ``[Z]`` over the extended states of ``tables``.

    ``labels`` (long, automaton label ids) are the labels the world emits: a world where each cell carries
    one proposition never reads ``{a, b}`` at once, and the distances must not count such shortcuts.

    Examples:
        >>> from torchrl_ltl.automata import LDGBA, product_tables
        >>> seq = LDGBA.from_ltl("F(a & F(b & F c)) & GF c", aps=["a", "b", "c"])  # pays on c after a, b
        >>> tables = product_tables(seq, reward_mode="accepting")
        >>> automaton_potential(tables, 1.0).tolist()  # the label {a, b, c} does it all at once
        [1.0, 1.0, 2.0]
        >>> one_each = torch.tensor([0, 0b001, 0b010, 0b100])  # {}, {a}, {b}, {c}
        >>> automaton_potential(tables, 1.0, one_each).tolist()
        [1.0, 2.0, 3.0]
    """
    num_z = tables.num_states
    reward, nxt = tables.reward, tables.next
    if labels is not None:
        reward, nxt = reward[:, labels], nxt[:, labels]
    pays = (reward > 0).any(-1)  # [Z]
    succ = [nxt]
    if tables.eps.numel():
        succ.append(torch.where(tables.eps >= 0, tables.eps, torch.arange(num_z)[:, None]))
    succ = torch.cat(succ, -1)  # [Z, L + E]
    inf = num_z + 1
    dist = torch.where(pays, 1, inf)
    for _ in range(num_z):  # Bellman-Ford on unit edges: at most Z rounds
        relaxed = torch.minimum(dist, dist[succ].min(-1).values + 1)
        if torch.equal(relaxed, dist):
            break
        dist = relaxed
    reachable = dist < inf
    if not reachable.any():
        raise ConfigError(
            "automaton_potential: no rewarded transition is reachable in the automaton; nothing to shape."
        )
    top = int(dist[reachable].max())
    return torch.where(reachable, (top + 1 - dist).to(torch.get_default_dtype()), 0.0) * float(scale)


class AutomatonShaping(Transform):
    """Adds ``γ^k Φ(z') - Φ(z)`` to the reward of sampled transitions (a replay-buffer transform).

    Potential-based shaping (Ng, Harada and Russell, 1999) keeps the optimal policies of the discounted
    product and gives a sparse task its intermediate signal: a move that brings the automaton one step
    closer to its next reward earns about ``scale``. ``z = q * num_visited + visited`` is the extended
    automaton state of :class:`~torchrl_ltl.automata.ProductTables` (``visited`` only in frontier mode),
    read at the root and at ``"next"``; ``k`` is ``"steps_to_next_obs"`` of n-step returns (1 without).
    On terminated transitions ``Φ(z') = 0``, so entering the rejecting sink costs ``Φ(z)``. Only what the
    learner samples changes: the env, the evaluations and every reported return keep the task's reward.

    Args:
        potential: ``Φ``, float ``[Z]`` (:func:`automaton_potential`).
        gamma: the learner's discount.
        num_visited: ``V`` of the tables (1 outside frontier mode).
        q_key, visited_key, reward_key, terminated_key, steps_key: tensordict keys.

    Examples:
        >>> from tensordict import TensorDict
        >>> shaping = AutomatonShaping(torch.tensor([2.0, 3.0, 0.0]), gamma=0.5)
        >>> td = TensorDict({"q": torch.tensor([0, 1]), "next": {"q": torch.tensor([1, 2]),
        ...     "reward": torch.zeros(2, 1), "terminated": torch.tensor([[False], [True]])}}, [2])
        >>> shaping(td)["next", "reward"].squeeze(-1).tolist()  # 0.5 * 3 - 2, then 0 - 3 (terminated)
        [-0.5, -3.0]
    """

    def __init__(
        self,
        potential: torch.Tensor,
        gamma: float,
        *,
        num_visited: int = 1,
        q_key: NestedKey = "q",
        visited_key: NestedKey = "visited",
        reward_key: NestedKey = ("next", "reward"),
        terminated_key: NestedKey = ("next", "terminated"),
        steps_key: NestedKey = "steps_to_next_obs",
    ) -> None:
        super().__init__(in_keys=[q_key], out_keys=[reward_key])
        self.register_buffer("potential", torch.as_tensor(potential, dtype=torch.get_default_dtype()))
        self.gamma, self.num_visited = float(gamma), int(num_visited)
        self.q_key, self.visited_key, self.reward_key = q_key, visited_key, reward_key
        self.terminated_key, self.steps_key = terminated_key, steps_key

    def _z(self, tensordict: TensorDictBase) -> torch.Tensor:
        q = tensordict.get(self.q_key, None)
        if q is None:
            raise ConfigError(f"AutomatonShaping: the sample has no {self.q_key!r}; store it in the replay buffer.")
        return extended_state(q, tensordict.get(self.visited_key, None), self.num_visited)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        reward = tensordict.get(self.reward_key)
        phi = self.potential[self._z(tensordict)]
        phi_next = self.potential[self._z(tensordict.get("next"))]
        terminated = tensordict.get(self.terminated_key).reshape(phi_next.shape)
        steps = tensordict.get(self.steps_key, None)
        discount = self.gamma if steps is None else self.gamma ** steps.reshape(phi.shape).to(phi.dtype)
        shaped = discount * phi_next.masked_fill(terminated, 0.0) - phi
        tensordict.set(self.reward_key, reward + shaped.reshape(reward.shape).to(reward.dtype))
        return tensordict

    def __repr__(self) -> str:
        return f"{type(self).__name__}(states={self.potential.numel()}, gamma={self.gamma})"


def make_automaton_shaping(
    model: PLPOMDP, ldgba: LDGBA, *, scale: float, gamma: float, reward_mode: str
) -> AutomatonShaping:
    """:class:`AutomatonShaping` of a task on a world: the potential over the labels the world emits.

    Examples:
        >>> from torchrl_ltl.envs import office_model
        >>> model = office_model("one_direction", task="task2")
        >>> task = LDGBA.from_ltl("(!(a | c) U Print) & (!Sply U (a | c)) & F Sply & G !S", aps=model.aps)
        >>> make_automaton_shaping(model, task, scale=10.0, gamma=0.99, reward_mode="frontier").potential.tolist()
        [10.0, 20.0, 30.0, 40.0, 0.0]
    """
    tables = product_tables(ldgba, reward_mode=reward_mode)
    values, probs = model.label_distribution()
    labels = LabelProjection(model.aps, ldgba.aps)(values)[probs > 0].unique()
    potential = automaton_potential(tables, scale, labels)
    return AutomatonShaping(potential, gamma, num_visited=tables.num_visited)
