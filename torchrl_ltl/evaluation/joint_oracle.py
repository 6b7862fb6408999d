"""The joint oracle of the warehouse: value iteration on the two agents' fully observable joint product."""

from __future__ import annotations

import warnings

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tqdm import tqdm

from .._checks import check_finite
from ..automata import LDGBA, LabelProjection, extended_state, product_tables
from ..defaults import DEFAULT_GAMMA, DEFAULT_REWARD, DEFAULT_REWARD_MODE
from ..envs import Warehouse, WarehouseEnv, warehouse_automaton
from ..envs._warehouse_rules import BOX_STATUSES, box_step, stay_if_occupied
from ..errors import ConfigError, ShapeError

__all__ = ["JointOracle", "JointOraclePolicy"]

_NUM_BOX = len(BOX_STATUSES)
#: Per-agent metrics of :meth:`JointOracle.expected` and :meth:`JointOracle.rollout`, per episode.
AGENT_METRICS = ("delivered", "picked_up", "accepting", "reward")


class JointOracle:
    """Optimal joint policy of the two-agent warehouse when both agents see everything.

    The joint product state is ``(c0, c1, box0, box1, z0, z1)``: both agents' cells (never equal), both
    box statuses (:data:`~torchrl_ltl.envs.BOX_STATUSES`, the env's joint flags) and both automaton
    states (extended with the visited sets in ``frontier`` mode, see
    :class:`~torchrl_ltl.automata.ProductTables`). A joint action is one action per agent (5 × 5). One step
    is the env's: each agent's noisy move, :func:`~torchrl_ltl.envs.resolve_moves`, then
    :func:`~torchrl_ltl.envs.box_step` gives both labels, and each agent's automaton reads its own
    label. The team reward is the sum of the two automaton rewards of ``reward_mode`` (on the paper's
    two-state automaton every mode pays the same: each pick-up and each delivery); the episode ends when
    either automaton enters its rejecting sink and ``terminate_on_sink``.

    States are indexed as ``(pair, column)``: :attr:`pairs` lists the cell pairs, :attr:`columns` the
    ``(box0, box1, z0, z1)`` combinations reachable from reset (a closure over every pair, so values are
    exact; with the paper's automaton ``z`` always equals "carrying", which leaves 8 of 36). Nothing
    ``[S, A, S]``-dense over joint states is built: because agent 0 moves first, a step factors into
    agent 0's move (to an intermediate pair), then agent 1's, so a Bellman sweep is two batched products
    over each agent's 3 sparse outcomes, then a lookup of the labels and automaton steps on the landing pair.

    Args:
        world: the warehouse (default the paper's map).
        ldgba: each agent's task automaton (default :func:`~torchrl_ltl.envs.warehouse_automaton`, the
            paper's ``GF(a & F b)``); its propositions must be among the world's ``("a", "b")``. It must
            have no ε-jumps.
        gamma: discount factor in ``(0, 1)``.
        reward: reward of a rewarded automaton transition.
        reward_mode: ``"accepting"``, ``"redesign"`` or ``"frontier"``.
        terminate_on_sink: whether an automaton entering its rejecting sink ends the episode.
        tol: value iteration stops when the largest change is below this.
        max_iter: safety bound on value-iteration sweeps.
        progress: show a progress bar over the sweeps.

    Examples:
        A 2×3 warehouse: ``a`` top left, ``b`` top right, the agents below them.

        >>> from torchrl_ltl.envs import Warehouse
        >>> oracle = JointOracle(Warehouse("a . b\\n0 . 1"), gamma=0.9)
        >>> oracle.num_pairs, oracle.num_columns, oracle.num_joint_states   # 6·5 pairs; z = carrying
        (30, 8, 240)
        >>> m = oracle.expected(steps=50)
        >>> [round(d, 2) for d in m["delivered"]], round(m["return_mean"], 1)
        ([7.4, 7.48], 305.6)
    """

    def __init__(
        self,
        world: Warehouse | None = None,
        ldgba: LDGBA | None = None,
        *,
        gamma: float = DEFAULT_GAMMA,
        reward: float = DEFAULT_REWARD,
        reward_mode: str = DEFAULT_REWARD_MODE,
        terminate_on_sink: bool = True,
        tol: float = 1e-6,
        max_iter: int = 100_000,
        progress: bool = False,
    ) -> None:
        world = Warehouse() if world is None else world
        ldgba = warehouse_automaton() if ldgba is None else ldgba
        if not isinstance(world, Warehouse):
            raise ConfigError(f"world must be a Warehouse, got {type(world).__name__}.")
        if not isinstance(ldgba, LDGBA):
            raise ConfigError(f"ldgba must be an LDGBA, got {type(ldgba).__name__}.")
        if ldgba.num_eps:
            raise ConfigError(
                f"the joint oracle takes automata without ε-jumps; this one has {ldgba.num_eps} per state. "
                f"Translate the task to a deterministic automaton (GF(a & F b) has one)."
            )
        if not 0.0 < gamma < 1.0:
            raise ConfigError(f"gamma={gamma!r} must lie strictly between 0 and 1 for value iteration.")
        check_finite("reward", reward, "JointOracle")
        if not tol > 0 or isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
            raise ConfigError(f"tol={tol!r} must be > 0 and max_iter={max_iter!r} a positive int.")
        self.world, self.ldgba = world, ldgba
        self.gamma, self.reward, self.reward_mode = float(gamma), float(reward), reward_mode
        self.terminate_on_sink = terminate_on_sink
        self.tables = product_tables(ldgba, reward=reward, reward_mode=reward_mode)
        self._project = LabelProjection(world.aps, ldgba.aps)
        self._build_pairs()
        self._build_moves()
        self._build_landing()
        self._values, self.iterations = self._value_iteration(tol, max_iter, progress)
        self._actions = self._joint_q(self._values).argmax(1)  # [P, C]: a0 * A + a1

    # ------------------------------------------------------------------ tables
    def _build_pairs(self) -> None:
        num_cells = self.world.num_states
        c0, c1 = torch.meshgrid(torch.arange(num_cells), torch.arange(num_cells), indexing="ij")
        distinct = c0 != c1
        #: long [P, 2]: agent 0's and agent 1's cell of each pair.
        self.pairs = torch.stack([c0[distinct], c1[distinct]], -1)
        #: long [S, S]: pair id of two distinct cells, -1 on the diagonal.
        self.pair_id = torch.full((num_cells, num_cells), -1, dtype=torch.long)
        self.pair_id[self.pairs[:, 0], self.pairs[:, 1]] = torch.arange(len(self.pairs))

    def _build_moves(self) -> None:
        """Each agent's sparse outcomes and the pairs they lead to: agent 0 from ``(c0, c1)``, agent 1 after it."""
        transitions = self.world.model.transitions
        width = int((transitions > 0).sum(-1).max())
        prob, target = transitions.topk(width, dim=-1)  # [S, A, M]
        c0, c1 = self.pairs[:, 0, None, None], self.pairs[:, 1, None, None]
        # Agent 0 moves with agent 1 in place: pairs (c0, c1) -> intermediate pairs (n0, c1).
        n0 = stay_if_occupied(c0, target[self.pairs[:, 0]], c1)
        self._first = self.pair_id[n0, c1.expand_as(n0)]  # [P, A, M]
        self._first_p = prob[self.pairs[:, 0]]
        # Agent 1 moves with agent 0 in its new cell: intermediate pairs (n0, c1) -> landing pairs (n0, n1).
        n1 = stay_if_occupied(c1, target[self.pairs[:, 1]], c0)
        self._second = self.pair_id[c0.expand_as(n1), n1]  # [P, A, M], indexed by the intermediate pair
        self._second_p = prob[self.pairs[:, 1]]
        # The same as sparse [P·A, P] matrices: one CSR product per stage made the sweep ~3x faster than
        # batched 1×M products over the gathered outcomes (1.3 vs 3.6 ms on the paper map, one thread).
        self._first_matrix = _stage_matrix(self._first, self._first_p)
        self._second_matrix = _stage_matrix(self._second, self._second_p)

    def _build_landing(self) -> None:
        """Per landing pair and column before it: labels, the column after, rewards; then the reachable columns."""
        t = self.tables
        num_z, num_p, num_f = t.num_states, len(self.pairs), _NUM_BOX**2
        # Dense over every (box0, box1, z0, z1) code first: [P, F, Z, Z] is small.
        code = torch.arange(num_f * num_z * num_z).view(num_f, num_z, num_z)
        flag, z0, z1 = code // (num_z * num_z), code // num_z % num_z, code % num_z
        box = torch.stack([flag // _NUM_BOX, flag % _NUM_BOX], -1).expand(num_p, -1, -1, -1, -1)
        cell_labels = self.world.cell_labels[self.pairs][:, None, None, None, :].expand_as(box)
        labels, new_box = box_step(box, cell_labels)  # [P, F, Z, Z, 2]
        task = self._project(labels)
        z = torch.stack([z0, z1], -1).expand_as(task)
        z_next = t.next[z, task]
        sink_next, sink_now = t.sink[z_next].any(-1), t.sink[z].any(-1)
        next_code = ((new_box[..., 0] * _NUM_BOX + new_box[..., 1]) * num_z + z_next[..., 0]) * num_z + z_next[..., 1]

        # Columns reachable from reset, over every landing pair (a closure, so nothing reachable is cut).
        next_code = next_code.flatten(1)  # [P, K]
        reach = torch.zeros(code.numel(), dtype=torch.bool)
        _, box0, z_start = self._reset_state()
        reach[((box0[0] * _NUM_BOX + box0[1]) * num_z + z_start[0]) * num_z + z_start[1]] = True
        while True:
            grown = reach.clone()
            grown[next_code[:, reach].reshape(-1)] = True
            if torch.equal(grown, reach):
                break
            reach = grown
        kept = reach.nonzero().squeeze(-1)
        column_of_code = torch.full((code.numel(),), -1, dtype=torch.long)
        column_of_code[kept] = torch.arange(len(kept))
        #: long [C, 4]: (box0, box1, z0, z1) of each column.
        self.columns = torch.stack([flag // _NUM_BOX, flag % _NUM_BOX, z0, z1], -1).view(-1, 4)[kept]
        #: long [3, 3, Z, Z]: column id of (box0, box1, z0, z1), -1 where unreachable.
        self.column_id = column_of_code.view(_NUM_BOX, _NUM_BOX, num_z, num_z)

        def columns(x: torch.Tensor) -> torch.Tensor:  # [P, F, Z, Z, ...] -> [P, C, ...]
            return x.flatten(1, 3)[:, kept]

        pair = torch.arange(num_p)[:, None]
        self._landing = (
            pair * len(kept) + column_of_code[columns(next_code.view(num_p, num_f, num_z, num_z))]
        ).reshape(-1)
        self._labels = columns(labels)  # [P, C, 2] world bits
        self._z_reward = columns(t.reward.to(torch.float64)[z, task])  # [P, C, 2]
        self._z_accepting = columns(t.accepting[z, task].to(torch.float64))
        ended = columns(sink_next)
        self._alive = (~ended if self.terminate_on_sink else torch.ones_like(ended)).to(torch.float64)
        self._entering_sink = (ended & ~columns(sink_now)).to(torch.float64)
        self._team_reward = self._z_reward.sum(-1)

    def _reset_state(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(cells, box, z)`` after reset, each long ``[2]``: start cells, boxes available, first labels read."""
        cells = torch.tensor(self.world.starts)
        labels, box = box_step(torch.zeros(2, dtype=torch.long), self.world.cell_labels[cells])
        return cells, box, self.tables.initial[self._project(labels)]

    # ------------------------------------------------------------------ Bellman operator
    def _after_landing(self, V: torch.Tensor, gain: torch.Tensor, gamma: float) -> torch.Tensor:
        """``[..., P, C]``: ``gain`` of landing on a pair from a column, plus ``gamma`` times what follows."""
        return gain + gamma * self._alive * V.flatten(-2)[..., self._landing].unflatten(-1, self._alive.shape)

    def _expect_moves(self, W: torch.Tensor) -> torch.Tensor:
        """``[P, A0, A1, C]``: expectation of ``W`` ``[P, C]`` over agent 0's, then agent 1's, outcomes."""
        num_p, num_a, _ = self._first.shape
        after_second = (self._second_matrix @ W).view(num_p, -1)  # [P, A1·C], rows: intermediate pairs
        return (self._first_matrix @ after_second).view(num_p, num_a, num_a, -1)

    def _joint_q(self, V: torch.Tensor) -> torch.Tensor:
        """``[P, A·A, C]`` joint action values (joint action ``a0 * A + a1``)."""
        q = self._expect_moves(self._after_landing(V, self._team_reward, self.gamma))
        return q.flatten(1, 2)

    def _value_iteration(self, tol: float, max_iter: int, progress: bool) -> tuple[torch.Tensor, int]:
        V = torch.zeros(self._alive.shape, dtype=torch.float64)
        bar = tqdm(desc="joint value iteration", unit="sweep", disable=not progress, leave=False)
        try:
            for it in range(1, max_iter + 1):
                new = self._joint_q(V).amax(1)
                delta = (new - V).abs().max().item()
                V = new
                bar.update()
                bar.set_postfix(change=f"{delta:.2g}", refresh=False)
                if delta < tol:
                    return V, it
        finally:
            bar.close()
        raise RuntimeError(f"value iteration did not converge within {max_iter} sweeps (last change {delta:g}).")

    # ------------------------------------------------------------------ sizes
    @property
    def num_actions(self) -> int:
        """Actions per agent."""
        return self.world.num_actions

    @property
    def num_pairs(self) -> int:
        """Pairs of distinct cells the two agents can stand on."""
        return len(self.pairs)

    @property
    def num_columns(self) -> int:
        """Reachable ``(box0, box1, z0, z1)`` combinations."""
        return len(self.columns)

    @property
    def num_joint_states(self) -> int:
        """Joint product states value iteration runs on: pairs × columns."""
        return self.num_pairs * self.num_columns

    # ------------------------------------------------------------------ results
    def values(self) -> torch.Tensor:
        """Optimal discounted team values ``[P, C]`` (rows :attr:`pairs`, columns :attr:`columns`)."""
        return self._values.clone()

    def joint_actions(self) -> torch.Tensor:
        """Greedy joint action table ``[P, C, 2]``: each agent's action."""
        return torch.stack([self._actions // self.num_actions, self._actions % self.num_actions], -1)

    def joint_successors(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(pairs, probs)`` ``[P, A·A, M·M]``: landing pair id and probability of each joint move outcome.

        Composed from the two stages the Bellman sweep uses (for inspection and tests); joint action
        ``a0 * A + a1``, outcome ``k0 * M + k1``.
        """
        landing = self._second[self._first]  # [P, A0, M0, A1, M1]
        probs = self._first_p[:, :, :, None, None] * self._second_p[self._first]
        num_p, num_a, m = self._first.shape
        order = (0, 1, 3, 2, 4)
        return (
            landing.permute(order).reshape(num_p, num_a * num_a, m * m),
            probs.permute(order).reshape(num_p, num_a * num_a, m * m),
        )

    def joint_q(self) -> torch.Tensor:
        """Optimal discounted team action values ``[P, A·A, C]`` (joint action ``a0 * A + a1``).

        One Bellman backup of :meth:`values`: the expected team reward of the joint move plus ``gamma``
        times the optimal value of where it lands (QMDP averages these over a belief).
        """
        return self._joint_q(self._values)

    def predict(self, belief: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Where a batch of distributions over joint states goes after one joint step, before any percept.

        The factored step of the Bellman sweep, pushed forward: agent 0's move (to an intermediate pair),
        agent 1's, then the labels, box statuses and automaton states read on the landing pair. No
        state is dropped for entering the rejecting sink: the result sums to what ``belief`` sums to.

        Args:
            belief: float ``[B, P, C]``, one distribution over (pair, column) per row.
            actions: long ``[B, 2]``, each row's joint action (agent 0's, agent 1's).

        Returns:
            float ``[B, P, C]``, the distribution after the step.

        Raises:
            ShapeError: ``belief`` or ``actions`` of another shape.
            ConfigError: actions outside ``0..A-1``.

        Examples:
            >>> from torchrl_ltl.envs import Warehouse
            >>> oracle = JointOracle(Warehouse("a . b\\n0 . 1"), gamma=0.9)
            >>> start = torch.zeros(1, oracle.num_pairs, oracle.num_columns, dtype=torch.float64)
            >>> start[(0, *oracle.initial_state())] = 1.0
            >>> after = oracle.predict(start, torch.tensor([[0, 0]]))   # both agents try to go up
            >>> int((after > 0).sum()), round(float(after.sum()), 6)   # 3 x 3 outcomes, 2 land alike
            (8, 1.0)
        """
        num_p, num_c = self._values.shape
        if belief.dim() != 3 or tuple(belief.shape[1:]) != (num_p, num_c):
            raise ShapeError(
                f"belief must have shape [B, {num_p}, {num_c}] (rows, pairs, columns), got {list(belief.shape)}."
            )
        if tuple(actions.shape) != (belief.shape[0], 2):
            raise ShapeError(
                f"actions must have shape [{belief.shape[0]}, 2] (rows, agents), got {list(actions.shape)}."
            )
        if actions.is_floating_point() or actions.dtype == torch.bool:
            raise ConfigError(f"actions must hold integer action ids, got {actions.dtype}.")
        if actions.numel() and (actions.min() < 0 or actions.max() >= self.num_actions):
            raise ConfigError(f"actions must lie in 0..{self.num_actions - 1}, got {actions.unique().tolist()}.")
        actions = actions.long()
        mid = _push(belief, self._first, self._first_p.to(belief.dtype), actions[:, 0])
        landed = _push(mid, self._second, self._second_p.to(belief.dtype), actions[:, 1]).flatten(1)
        out = torch.zeros_like(landed).index_add_(1, self._landing, landed)
        return out.view_as(belief)

    def initial_state(self) -> tuple[int, int]:
        """``(pair, column)`` after reset: agents on their start cells, boxes available, first labels read."""
        cells, box, z = self._reset_state()
        return int(self.pair_id[cells[0], cells[1]]), int(self.column_id[box[0], box[1], z[0], z[1]])

    def initial_value(self) -> float:
        """Optimal expected discounted team return from the reset state."""
        return float(self._values[self.initial_state()])

    def policy(self, **keys) -> JointOraclePolicy:
        """The greedy joint policy as a TensorDict module (see :class:`JointOraclePolicy` for the keys)."""
        return JointOraclePolicy(
            self.joint_actions(), self.pair_id, self.column_id, num_visited=self.tables.num_visited, **keys
        )

    def expected(self, steps: int, actions: torch.Tensor | None = None) -> dict[str, float | tuple[float, float]]:
        """Exact expected metrics of a stationary joint policy over episodes of ``steps`` steps from reset.

        Args:
            steps: steps per episode (the paper's 300).
            actions: long ``[P, C, 2]`` joint action table; default the greedy one.

        Returns:
            ``return_mean`` (team reward summed over the episode, undiscounted), ``trap_rate``
            (probability that an automaton enters its rejecting sink) and, per agent as a pair,
            ``delivered`` (boxes dropped on a ``b`` cell), ``picked_up`` (boxes picked up), ``accepting``
            (accepting automaton transitions) and ``reward`` (the agent's own automaton reward).
        """
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ConfigError(f"steps must be a non-negative int, got {steps!r}.")
        actions = self.joint_actions() if actions is None else torch.as_tensor(actions)
        if actions.is_floating_point() or actions.dtype == torch.bool:
            raise ConfigError(f"actions must hold integer action ids, got {actions.dtype}.")
        shape = (*self._values.shape, 2)
        if tuple(actions.shape) != shape:
            raise ConfigError(
                f"actions must have shape {list(shape)} (pair, column, agent), got {list(actions.shape)}."
            )
        if actions.min() < 0 or actions.max() >= self.num_actions:
            raise ConfigError(f"actions must lie in 0..{self.num_actions - 1}.")
        gains = {"return_mean": self._team_reward, "trap_rate": self._entering_sink}
        per_agent = {
            "delivered": (self._labels >> 1 & 1).to(torch.float64),
            "picked_up": (self._labels & 1).to(torch.float64),
            "accepting": self._z_accepting,
            "reward": self._z_reward,
        }
        for name, table in per_agent.items():
            for agent in (0, 1):
                gains[f"{name}_{agent}"] = table[..., agent]
        gain = torch.stack(list(gains.values()))  # [K, P, C]

        # The policy's Markov chain, sparse: from each (pair, column) x, each (k0, k1) outcome lands on the
        # pair-column y; G_{t+1}(x) = E[gain(y) + alive(y) G_t(landing(y))] = r(x) + (chain @ G_t)(x).
        num_p, num_c = self._values.shape
        a0, a1 = actions[..., 0], actions[..., 1]
        pair = torch.arange(num_p)[:, None]
        mid = self._first[pair, a0]  # [P, C, M0]
        land = self._second[mid, a1[..., None]]  # [P, C, M0, M1]
        prob = (self._first_p[pair, a0][..., :, None] * self._second_p[mid, a1[..., None]]).flatten(0, 1).flatten(1)
        pre_landing = (land * num_c + torch.arange(num_c)[:, None, None]).flatten(0, 1).flatten(1)  # [X, M0·M1]
        per_step = (gain.flatten(1)[:, pre_landing] * prob).sum(-1).T  # [X, K]
        chain = _sparse_rows(self._landing[pre_landing], prob * self._alive.reshape(-1)[pre_landing], len(prob))
        G = torch.zeros_like(per_step)
        for _ in range(steps):
            G = per_step + chain @ G
        G = G.T.reshape(gain.shape)
        totals = dict(zip(gains, G[(slice(None), *self.initial_state())].tolist(), strict=True))
        out: dict[str, float | tuple[float, float]] = {
            "return_mean": totals["return_mean"],
            "trap_rate": totals["trap_rate"],
        }
        for name in AGENT_METRICS:
            out[name] = (totals[f"{name}_0"], totals[f"{name}_1"])
        return out

    def rollout(self, env: WarehouseEnv, steps: int | None = None) -> dict[str, float | tuple[float, float]]:
        """Monte-Carlo estimate of :meth:`expected` by running the greedy joint policy in ``env``.

        Each of ``env.num_envs`` rows is one episode from reset. Each agent's automaton state is tracked
        from its labels with the same tables (``("agents", "q")`` and, in frontier mode,
        ``("agents", "visited")`` are written for the policy). Collisions are counted from the env's
        privileged cells.

        Args:
            env: a :class:`~torchrl_ltl.envs.WarehouseEnv` of the same world.
            steps: steps per episode; default ``env.max_steps``.

        Returns:
            The keys of :meth:`expected` (means over episodes), plus ``return_std`` (team return) and
            ``collisions`` (mean number of steps on which both agents stood in one cell; 0 by design),
            ``delivered_std`` (per agent).
        """
        if not isinstance(env, WarehouseEnv):
            raise ConfigError(f"env must be a WarehouseEnv, got {type(env).__name__}.")
        same = (
            env.world.starts == self.world.starts
            and torch.equal(env.world.model.transitions, self.world.model.transitions)
            and torch.equal(env.world.cell_labels, self.world.cell_labels)
        )
        if not same:
            raise ConfigError("env runs another warehouse than this oracle's: build both from the same Warehouse.")
        steps = env.max_steps if steps is None else steps
        bad = isinstance(steps, bool) or not isinstance(steps, int) or steps < 1
        if bad or (env.max_steps is not None and steps > env.max_steps):
            raise ConfigError(f"steps={steps!r} must be a positive int no larger than env.max_steps={env.max_steps}.")
        t = self.tables
        policy = self.policy().to(env.device)
        table_next, table_reward = t.next.to(env.device), t.reward.to(env.device, torch.float64)
        table_accepting, table_sink = t.accepting.to(env.device), t.sink.to(env.device)
        td = env.reset()
        z = t.initial.to(env.device)[self._project(td["agents", "label"])]
        num = env.num_envs
        alive = torch.ones(num, dtype=torch.bool, device=env.device)
        sums = {name: torch.zeros(num, 2, dtype=torch.float64, device=env.device) for name in AGENT_METRICS}
        trapped = torch.zeros(num, dtype=torch.bool, device=env.device)
        collisions = torch.zeros(num, dtype=torch.float64, device=env.device)
        for _ in range(steps):
            td["agents", "q"] = t.q_of(z)
            td["agents", "visited"] = t.visited_of(z)
            nxt = env.step(policy(td))["next"]
            label = nxt["agents", "label"]
            task = self._project(label)
            live = alive[:, None].to(torch.float64)
            sums["delivered"] += live * (label >> 1 & 1)
            sums["picked_up"] += live * (label & 1)
            sums["accepting"] += live * table_accepting[z, task]
            sums["reward"] += live * table_reward[z, task]
            cells = nxt["agents", "state"]
            collisions += cells[:, 0] == cells[:, 1]
            z = table_next[z, task]
            entered = alive & table_sink[z].any(-1)
            trapped |= entered
            if self.terminate_on_sink:
                alive &= ~entered
            td = nxt
        team = sums["reward"].sum(-1)
        out: dict[str, float | tuple[float, float]] = {
            "return_mean": float(team.mean()),
            "return_std": float(team.std()) if num > 1 else 0.0,
            "trap_rate": float(trapped.double().mean()),
            "collisions": float(collisions.mean()),
        }
        for name in AGENT_METRICS:
            out[name] = tuple(sums[name].mean(0).tolist())
        out["delivered_std"] = tuple(sums["delivered"].std(0).tolist()) if num > 1 else (0.0, 0.0)
        return out


def _sparse_rows(columns: torch.Tensor, weights: torch.Tensor, num_columns: int) -> torch.Tensor:
    """CSR matrix ``[R, num_columns]`` whose row ``r`` has ``weights[r, k]`` at column ``columns[r, k]`` (summed)."""
    rows = torch.arange(columns.shape[0]).repeat_interleave(columns[0].numel())
    matrix = torch.sparse_coo_tensor(
        torch.stack([rows, columns.reshape(-1)]),
        weights.reshape(-1),
        (columns.shape[0], num_columns),
        check_invariants=True,
    )
    with warnings.catch_warnings():  # CSR is "beta" in torch; its products here are ~20x faster than COO's
        warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta state")
        return matrix.coalesce().to_sparse_csr()


def _push(belief: torch.Tensor, pairs: torch.Tensor, probs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """``[B, P, C]``: one agent's move of each row's ``action`` applied to ``belief`` (a stage of :meth:`predict`).

    ``pairs`` / ``probs`` ``[P, A, M]`` are the stage's outcome pairs and probabilities; the column stays.
    """
    num_b, num_p, num_c = belief.shape
    target = pairs[:, action].transpose(0, 1)  # [B, P, M]
    weight = probs[:, action].transpose(0, 1)
    source = belief[:, :, None, :] * weight[..., None]  # [B, P, M, C]
    index = target[..., None].expand_as(source)
    out = torch.zeros_like(belief)
    return out.scatter_add_(1, index.reshape(num_b, -1, num_c), source.reshape(num_b, -1, num_c))


def _stage_matrix(pairs: torch.Tensor, probs: torch.Tensor) -> torch.Tensor:
    """``[P·A, P]`` CSR: row ``(pair, action)`` holds the probability of each pair the move leads to."""
    return _sparse_rows(pairs.flatten(0, 1), probs.flatten(0, 1), pairs.shape[0])


class JointOraclePolicy(TensorDictModuleBase):
    """Acts for both agents from the privileged joint state with the joint oracle's action table.

    Reads ``state_key`` (both cells, long ``[N, 2]``), ``box_key`` (both box statuses ``[N, 2]``),
    ``q_key`` (both automaton states ``[N, 2]``) and, in frontier mode, ``visited_key``; writes
    ``action_key`` (long ``[N, 2]``). Any batch shape works (the agent dim last).

    Args:
        actions: long ``[P, C, 2]`` (from :meth:`JointOracle.joint_actions`).
        pair_id: long ``[S, S]``, pair id of two distinct cells (:attr:`JointOracle.pair_id`).
        column_id: long ``[3, 3, Z, Z]``, column of ``(box0, box1, z0, z1)`` (:attr:`JointOracle.column_id`).
        num_visited: ``2**num_sets`` in frontier mode, else 1.
        state_key, box_key, q_key, visited_key, action_key: tensordict keys.

    Raises:
        ConfigError: in :meth:`forward`, for a state the oracle has no action for (both agents in one
            cell, or automaton states that the boxes cannot go with).
    """

    def __init__(
        self,
        actions: torch.Tensor,
        pair_id: torch.Tensor,
        column_id: torch.Tensor,
        *,
        num_visited: int = 1,
        state_key=("agents", "state"),
        box_key=("agents", "box"),
        q_key=("agents", "q"),
        visited_key=("agents", "visited"),
        action_key=("agents", "action"),
    ) -> None:
        super().__init__()
        self.in_keys = [state_key, box_key, q_key] + ([visited_key] if num_visited > 1 else [])
        self.out_keys = [action_key]
        self.num_visited = num_visited
        self.register_buffer("table", actions.clone())
        self.register_buffer("pair_id", pair_id.clone())
        self.register_buffer("column_id", column_id.clone())

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        cells = tensordict.get(self.in_keys[0])
        box = tensordict.get(self.in_keys[1])
        visited = tensordict.get(self.in_keys[3]) if self.num_visited > 1 else None
        z = extended_state(tensordict.get(self.in_keys[2]), visited, self.num_visited)
        pair = self.pair_id[cells[..., 0], cells[..., 1]]
        column = self.column_id[box[..., 0], box[..., 1], z[..., 0], z[..., 1]]
        if (pair < 0).any() or (column < 0).any():
            raise ConfigError(
                "a joint state the oracle never reaches: both agents in one cell, or automaton states that do "
                "not go with the box statuses (track q from the env's labels, starting at the reset label)."
            )
        tensordict.set(self.out_keys[0], self.table[pair, column])
        return tensordict
