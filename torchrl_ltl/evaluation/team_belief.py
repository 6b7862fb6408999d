"""The warehouse's team yardstick: the QMDP policy over the exact belief of both agents' pooled percepts."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey

from ..automata import extended_state
from ..errors import ConfigError, ProbabilityError, ShapeError
from .joint_oracle import JointOracle

__all__ = ["TeamBelief", "TeamBeliefPolicy"]


class TeamBelief:
    """Exact Bayes filter over the warehouse's joint product state, given what the two agents see together.

    The hidden joint state is the :class:`JointOracle`'s ``(pair, column)``: both cells, both box
    statuses and both (extended) automaton states. What the decentralised agents of
    :func:`~torchrl_ltl.envs.make_warehouse_env` perceive is each one's observation index (their
    windows hold its features, one-hot row ++ column, a one-to-one code of the observed cell), each
    one's own action and each one's automaton state (its q history; the partner's reaches it as the
    message). The filter conditions on exactly the union of these: both observation indices, both
    actions, both automaton states; never on the cells, the box statuses or the labels. The box
    statuses are not observed, but they follow from the automaton states' history, so the filter
    recovers them where the percepts tell them apart.

    One step: the joint move of the :meth:`JointOracle.predict` (agent 0's noisy move, then agent 1's,
    then labels, boxes and automata on the landing cells), then each agent's observation likelihood
    ``Ω(c_i', o_i)`` multiplied in, then the landing columns kept whose automaton states are the two
    perceived. At reset both agents stand on their start cells with boxes available, so the belief
    starts as one state (checked against the first percepts).

    The belief is dense over the ``P × C`` joint states (13,776 on the paper's map), ``[B, P, C]`` for
    a batch of ``B`` rows; a step is two scatters over each agent's few move outcomes and one over the
    landing columns, never an ``[S, A, S]`` table.

    Args:
        oracle: the :class:`JointOracle` of the world and task (its tables give the joint move).

    Raises:
        ConfigError: ``oracle`` not a :class:`JointOracle`.

    Examples:
        >>> import torch
        >>> from torchrl_ltl.envs import Warehouse
        >>> from torchrl_ltl.evaluation import JointOracle
        >>> oracle = JointOracle(Warehouse("a . b\\n0 . 1"), gamma=0.9)
        >>> team = TeamBelief(oracle)
        >>> cells = torch.tensor(oracle.world.starts)
        >>> b = team.reset(cells[None], torch.zeros(1, 2, dtype=torch.long))  # observed the start cells
        >>> b.shape, float(b.max())
        (torch.Size([1, 30, 8]), 1.0)
        >>> b, likelihood = team.update(b, torch.tensor([[0, 0]]), cells[None], torch.zeros(1, 2, dtype=torch.long))
        >>> round(float(b.sum()), 6), int((b > 0).sum()) > 1   # both up, but seen where they were
        (1.0, True)
    """

    def __init__(self, oracle: JointOracle) -> None:
        if not isinstance(oracle, JointOracle):
            raise ConfigError(f"TeamBelief: oracle must be a JointOracle, got {type(oracle).__name__}.")
        self.oracle = oracle
        model = oracle.world.model
        observations = model.observations
        if observations.dim() != 2:
            raise ConfigError(
                "TeamBelief: the world's observations depend on the action ([S, A, O]); the warehouse env draws "
                "them from the cell alone ([S, O])."
            )
        dtype = torch.float64
        #: float64 ``[O, S]``: ``Ω(s, o)`` transposed, and at reset.
        self.observations = observations.to(dtype).T.contiguous()
        self.reset_observations = model.reset_observations().to(dtype).T.contiguous()
        self.num_pairs, self.num_columns = oracle.num_pairs, oracle.num_columns
        self.num_observations = model.num_observations
        self.num_z = oracle.tables.num_states
        self._cells = oracle.pairs  # [P, 2]
        self._z = oracle.columns[:, 2:]  # [C, 2]
        self._start = oracle.initial_state()

    # ------------------------------------------------------------------ filter
    def reset(self, observation: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """``[B, P, C]`` beliefs after the first percepts: ``observation`` and ``z`` long ``[B, 2]`` (per agent).

        Raises:
            ShapeError, ConfigError: percepts of another shape or outside their ranges.
            ProbabilityError: first percepts the reset state cannot give (another world or task).
        """
        num_b = self._check("reset", observation, z)
        prior = torch.zeros(num_b, self.num_pairs, self.num_columns, dtype=torch.float64)
        prior[:, self._start[0], self._start[1]] = 1.0
        joint = self._weigh(prior, self.reset_observations, observation, z)
        return self._normalise(joint, joint.sum((1, 2)), "the first observations and automaton states")

    def update(
        self, belief: torch.Tensor, action: torch.Tensor, observation: torch.Tensor, z_next: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One Bayes step: ``belief [B, P, C]``, then the joint ``action``, then ``observation`` and ``z_next``.

        ``action``, ``observation`` and ``z_next`` are long ``[B, 2]``, one entry per agent.

        Returns:
            ``(belief [B, P, C], likelihood [B])``: the posterior and ``P(observation, z_next | belief, action)``.

        Raises:
            ShapeError, ConfigError: inputs of another shape or outside their ranges.
            ProbabilityError: percepts of probability 0 under the belief (the env does not follow this model).
        """
        num_b = self._check("update", observation, z_next)
        if belief.dim() != 3 or tuple(belief.shape) != (num_b, self.num_pairs, self.num_columns):
            raise ShapeError(
                f"TeamBelief.update: belief must have shape [{num_b}, {self.num_pairs}, {self.num_columns}] "
                f"(rows, pairs, columns), got {list(belief.shape)}."
            )
        joint = self._weigh(self.oracle.predict(belief, action), self.observations, observation, z_next)
        likelihood = joint.sum((1, 2))
        return self._normalise(joint, likelihood, "observations and automaton states"), likelihood

    def _weigh(self, prior: torch.Tensor, table: torch.Tensor, observation: torch.Tensor, z: torch.Tensor):
        """``prior`` times both agents' observation likelihoods, on the columns of the perceived ``z``."""
        seen = table[observation[:, 0]][:, self._cells[:, 0]] * table[observation[:, 1]][:, self._cells[:, 1]]
        match = (self._z[None] == z[:, None]).all(-1)  # [B, C]
        return prior * seen[:, :, None] * match[:, None, :]

    def _check(self, owner: str, observation: torch.Tensor, z: torch.Tensor) -> int:
        for name, value, high in (("observation", observation, self.num_observations), ("z", z, self.num_z)):
            if not isinstance(value, torch.Tensor) or value.dim() != 2 or value.shape[1] != 2:
                shape = list(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
                raise ShapeError(
                    f"TeamBelief.{owner}: {name} must be a long tensor [B, 2] (rows, agents), got {shape}."
                )
            if value.is_floating_point() or value.dtype == torch.bool:
                raise ConfigError(f"TeamBelief.{owner}: {name} must hold integer ids, got {value.dtype}.")
            if value.numel() and (value.min() < 0 or value.max() >= high):
                raise ConfigError(
                    f"TeamBelief.{owner}: {name} ids must lie in 0..{high - 1}, got {value.unique().tolist()}."
                )
        if observation.shape[0] != z.shape[0]:
            raise ShapeError(
                f"TeamBelief.{owner}: observation has {observation.shape[0]} rows and z {z.shape[0]}; give one per row."
            )
        return observation.shape[0]

    @staticmethod
    def _normalise(joint: torch.Tensor, total: torch.Tensor, what: str) -> torch.Tensor:
        if (total <= 0).any():
            row = int((total <= 0).nonzero()[0, 0])
            raise ProbabilityError(
                f"TeamBelief: row {row} perceived {what} of probability 0 under the joint model; the env does not "
                "follow this filter's world and task (another map, noise, automaton or reward mode?)."
            )
        return joint / total[:, None, None]

    def __repr__(self) -> str:
        return f"TeamBelief(pairs={self.num_pairs}, columns={self.num_columns}, O={self.num_observations})"


class TeamBeliefPolicy(TensorDictModuleBase):
    """The centralised team yardstick of the warehouse: QMDP over the belief of both agents' pooled percepts.

    Tracks the :class:`TeamBelief` and chooses the joint action maximising the joint oracle's ``Q*``
    averaged over it, ``argmax_a Σ_x b(x) Q*(x, a)`` (:meth:`JointOracle.joint_q`; no value iteration
    of its own). It reads ``observation_key`` (both observation indices ``[N, 2]``), ``q_key`` (both
    automaton states ``[N, 2]``) and, in frontier mode, ``visited_key``: what the two decentralised agents
    perceive together, never the privileged ``"state"``, ``"box"`` or ``"label"``. It writes
    ``action_key`` (long ``[N, 2]``) and keeps its belief under ``belief_key`` (``"probs"`` ``[N, P, C]`` and
    the ``"action"`` it was updated for), which ``step_mdp`` carries to the next step; a tensordict
    without it (a fresh ``env.reset()``) or rows flagged by ``init_key`` start afresh. It serves as the
    joint policy of :func:`evaluate_agents`, as :meth:`JointOracle.policy` does.

    What its return means: a team whose members pooled all their information would reach it (up to
    Monte Carlo error), so it is a reachable team figure. Decentralised agents each know less than the
    pool, so every decentralised policy is also a policy of the centralised POMDP and the decentralised
    optimum is at most the centralised POMDP optimum; QMDP is one centralised policy, below that optimum
    and below the fully observable joint oracle. Learned agents that reach it close the gap to what full
    pooling with belief tracking achieves; the ratio to the joint oracle mixes that gap with the cost of
    not seeing the cells.

    Args:
        oracle: the :class:`JointOracle` of the env's world, task, reward and discount.
        observation_key, q_key, visited_key, action_key, belief_key, init_key: tensordict keys.

    Raises:
        ConfigError: ``oracle`` not a :class:`JointOracle`.
        ProbabilityError: in :meth:`forward`, percepts the joint model gives probability 0 (see
            :class:`TeamBelief`).

    Examples:
        >>> from torchrl_ltl.envs import Warehouse, make_warehouse_env
        >>> from torchrl_ltl.evaluation import JointOracle, evaluate_agents
        >>> world = Warehouse("a . b\\n0 . 1", observe_correct=0.6)
        >>> oracle = JointOracle(world, gamma=0.9)
        >>> env = make_warehouse_env(50, world=world, seed=0)
        >>> out = evaluate_agents(env, TeamBeliefPolicy(oracle), episodes=50, steps=50, oracle=oracle)
        >>> out["collisions"], sum(out["delivered"]) <= sum(out["oracle_delivered"]) + 1.0
        (0, True)
    """

    def __init__(
        self,
        oracle: JointOracle,
        *,
        observation_key: NestedKey = ("agents", "observation_index"),
        q_key: NestedKey = ("agents", "q"),
        visited_key: NestedKey = ("agents", "visited"),
        action_key: NestedKey = ("agents", "action"),
        belief_key: NestedKey = "team_belief",
        init_key: NestedKey = "is_init",
    ) -> None:
        super().__init__()
        self.belief = TeamBelief(oracle)
        self.num_actions = oracle.num_actions
        self.num_visited = oracle.tables.num_visited
        q = oracle.joint_q()  # [P, A·A, C]
        self.register_buffer("q_table", q.permute(0, 2, 1).reshape(-1, q.shape[1]).contiguous())  # [P·C, A·A]
        self.in_keys = [observation_key, q_key] + ([visited_key] if self.num_visited > 1 else [])
        self.out_keys = [action_key, belief_key]
        self.init_key = init_key

    def action_values(self, belief: torch.Tensor) -> torch.Tensor:
        """QMDP joint action values ``[B, A·A]`` of beliefs ``[B, P, C]`` (joint action ``a0 * A + a1``)."""
        return belief.flatten(1) @ self.q_table

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        shape = tensordict.batch_size
        observation = tensordict.get(self.in_keys[0]).reshape(-1, 2)
        visited = tensordict.get(self.in_keys[2]).reshape(-1, 2) if self.num_visited > 1 else None
        z = extended_state(tensordict.get(self.in_keys[1]).reshape(-1, 2), visited, self.num_visited)
        num = observation.shape[0]
        state = tensordict.get(self.out_keys[1], None)
        restart = torch.full((num,), state is None, dtype=torch.bool)
        init = tensordict.get(self.init_key, None)
        if init is not None:
            restart |= init.reshape(num, -1).any(-1).bool()
        belief = torch.empty(num, self.belief.num_pairs, self.belief.num_columns, dtype=torch.float64)
        if restart.any():
            belief[restart] = self.belief.reset(observation[restart], z[restart])
        go_on = ~restart
        if go_on.any():
            before = state.get("probs").reshape(num, *belief.shape[1:])[go_on]
            belief[go_on], _ = self.belief.update(
                before, state.get("action").reshape(num, 2)[go_on], observation[go_on], z[go_on]
            )
        joint = self.action_values(belief).argmax(-1)
        action = torch.stack([joint // self.num_actions, joint % self.num_actions], -1)
        tensordict.set(self.out_keys[0], action.reshape(*shape, 2))
        tensordict.set(
            self.out_keys[1],
            TensorDict(
                {"probs": belief.reshape(*shape, *belief.shape[1:]), "action": action.reshape(*shape, 2)},
                batch_size=shape,
            ),
        )
        return tensordict
