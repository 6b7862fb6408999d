"""The exact oracle: value iteration on the fully observable product MDP (world × LDGBA)."""

from __future__ import annotations

import warnings

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from .._checks import check_finite, check_gamma, check_steps
from ..automata import LDGBA, LabelProjection, extended_state, product_tables
from ..defaults import DEFAULT_GAMMA, DEFAULT_REWARD, DEFAULT_REWARD_MODE
from ..errors import ConfigError

__all__ = ["Oracle", "OraclePolicy"]


class Oracle:
    """Optimal policy and values of the fully observable product MDP.

    The product state is ``(s, z)``: the world state and the automaton state (extended with the visited
    acceptance sets in ``frontier`` mode, see :class:`~torchrl_ltl.automata.ProductTables`). Actions are
    the world's ``A`` moves followed by the automaton's ``E`` ε-jumps. Rewards and discount are those of
    training: the automaton reward of the chosen mode plus the world's own reward; an ε-jump earns nothing
    and is discounted like any step; entering the rejecting sink ends the episode when
    ``terminate_on_sink``.

    Args:
        model: a :class:`~torchrl_ltl.envs.PLPOMDP`, dense or sparse (its successor lists are used as they
            are), or anything with ``transitions [S, A, S]``, ``label_distribution()``, ``initial [S]``,
            ``aps`` and optionally ``rewards``.
        ldgba: the task automaton, or an LTL formula over the world's propositions (translated with
            ``LDGBA.from_ltl``); its propositions are matched to the world's by name.
        gamma: discount factor in ``(0, 1)``.
        reward: reward of a rewarded automaton transition.
        reward_mode: ``"frontier"`` (default), ``"accepting"`` or ``"redesign"``; see
            :func:`~torchrl_ltl.automata.product_tables`.
        terminate_on_sink: whether entering the rejecting sink ends the episode.
        tol: value iteration stops when the largest change is below this.
        max_iter: safety bound on value-iteration sweeps.

    Examples:
        A 1×3 corridor ``a . b``, start in the middle, moves always succeed; task ``GF(a & F b)``:

        >>> import torch
        >>> from types import SimpleNamespace
        >>> from torchrl_ltl.automata import LDGBA
        >>> T = torch.zeros(3, 2, 3)               # actions: left, right
        >>> T[torch.arange(3), 0, (torch.arange(3) - 1).clamp(min=0)] = 1
        >>> T[torch.arange(3), 1, (torch.arange(3) + 1).clamp(max=2)] = 1
        >>> world = SimpleNamespace(
        ...     transitions=T, initial=torch.tensor([0, 1.0, 0]), aps=("a", "b"), rewards=None,
        ...     label_distribution=lambda: (torch.tensor([[1], [0], [2]]), torch.ones(3, 1)))
        >>> task = LDGBA(["a", "b"], [[0, 1, 0, 1], [1, 1, 0, 0]], [[0, 1, 0, 1], [0, 0, 1, 1]])
        >>> oracle = Oracle(world, task, gamma=0.5, reward=1.0)
        >>> round(oracle.initial_value(), 4)     # rewarded every second step: 1 + 1/4 + 1/16 + ...
        1.3333
        >>> oracle.expected(steps=6)["return_mean"]
        3.0
    """

    def __init__(
        self,
        model,
        ldgba: LDGBA | str,
        *,
        gamma: float = DEFAULT_GAMMA,
        reward: float = DEFAULT_REWARD,
        reward_mode: str = DEFAULT_REWARD_MODE,
        terminate_on_sink: bool = True,
        tol: float = 1e-6,
        max_iter: int = 1_000_000,
    ) -> None:
        gamma = check_gamma(gamma, "Oracle")
        check_finite("reward", reward, "Oracle")
        if isinstance(ldgba, str):  # an LTL formula over the world's propositions
            ldgba = LDGBA.from_ltl(ldgba, aps=model.aps)
        if not isinstance(ldgba, LDGBA):
            raise ConfigError(
                f"Oracle: the task must be an LDGBA or an LTL formula string, got {type(ldgba).__name__}."
            )
        self.model, self.ldgba = model, ldgba
        self.gamma, self.reward, self.reward_mode = float(gamma), float(reward), reward_mode
        self.terminate_on_sink = terminate_on_sink
        self.tables = product_tables(ldgba, reward=reward, reward_mode=reward_mode)
        dtype = torch.float64

        if getattr(model, "is_sparse", False):
            # A sparse model's successor lists are already what the Bellman sweep gathers ([S, A, M]).
            table = model.sparse_transitions()
            self.num_states, self.num_actions, _ = table.shape
            self._succ, self._succ_p = table.index, table.probs
            self._r_model = model.expected_rewards()
        else:
            transitions = torch.as_tensor(model.transitions, dtype=dtype)
            self.num_states, self.num_actions, _ = transitions.shape
            # Sparse successors: grid worlds have a handful of s' per (s, a), so gather instead of S×S products.
            width = int((transitions > 0).sum(-1).max())
            self._succ_p, self._succ = transitions.topk(width, dim=-1)  # [S, A, M]
            model_rewards = getattr(model, "rewards", None)
            if model_rewards is None:
                self._r_model = torch.zeros(self.num_states, self.num_actions, dtype=dtype)
            else:
                r = torch.as_tensor(model_rewards, dtype=dtype).expand_as(transitions)
                self._r_model = (transitions * r).sum(-1)

        values, probs = model.label_distribution()
        task_labels = LabelProjection(model.aps, ldgba.aps)(torch.as_tensor(values, dtype=torch.long))
        self._label_p = torch.as_tensor(probs, dtype=dtype)  # [S, K]
        self._label_l = task_labels  # [S, K]
        t = self.tables
        self._z_next = t.next[:, task_labels]  # [Z, S, K]
        self._z_reward = t.reward.to(dtype)[:, task_labels]
        self._z_accepting = t.accepting[:, task_labels].to(dtype)
        self._alive = (~t.sink).to(dtype) if terminate_on_sink else torch.ones(t.num_states, dtype=dtype)
        self._initial = torch.as_tensor(model.initial, dtype=dtype)
        # The sweep's layouts, state-major ([S, Z, K], [S·A·M]): gathers of whole rows of Z values.
        self._zn = self._z_next.permute(1, 0, 2).contiguous()
        self._zn_flat = self._zn.reshape(self.num_states, -1)
        self._alive_next = self._alive[self._zn]
        self._z_reward_szk = self._z_reward.permute(1, 0, 2).contiguous()
        # E over successors as one CSR product [S·A, S] @ [S, Z]: measured ~8x faster than gathering the M
        # successors' rows one by one (1.3-2.5 vs 15-17 ms a sweep on 100 x 100, one thread), same sums.
        num_rows, width = self.num_states * self.num_actions, self._succ.shape[-1]
        crow = torch.arange(0, num_rows * width + 1, width)
        # Built as is, not coalesced (rows keep their successors in order: the sums are the gather's); columns
        # may be unsorted or repeated (padding), which the product allows but the invariant check rejects.
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta state")
            self._succ_matrix = torch.sparse_csr_tensor(
                crow,
                self._succ.reshape(-1),
                self._succ_p.reshape(-1),
                (num_rows, self.num_states),
                check_invariants=False,
            )
        self._world_reward = bool(self._r_model.any())  # adding 0.0 changes no value: skip it
        self._r_model_full = self._r_model[:, :, None].expand(-1, -1, self.tables.num_states).contiguous()

        self._values, self.iterations = self._value_iteration(tol, max_iter)
        self._q = self._q_values(self._values)

    # ------------------------------------------------------------------ Bellman operator
    def _after_move(self, V: torch.Tensor, per_step: torch.Tensor, gamma: float) -> torch.Tensor:
        """``U[z, s'] = E_label[per_step + gamma * alive(z') * V[s', z']]`` for landing in ``s'`` from ``z``."""
        s_idx = torch.arange(self.num_states)[None, :, None]
        cont = self._alive[self._z_next] * V[s_idx, self._z_next]
        return ((per_step + gamma * cont) * self._label_p[None]).sum(-1)

    def _move_q(self, U: torch.Tensor, immediate: torch.Tensor) -> torch.Tensor:
        """``[S, Z, A]``: immediate world reward plus the expectation of ``U`` over successors."""
        landed = (U[:, self._succ] * self._succ_p[None]).sum(-1)  # [Z, S, A]
        return immediate[:, None, :] + landed.permute(1, 0, 2)

    def _eps_q(self, V: torch.Tensor) -> torch.Tensor:
        """``[S, Z, E]``: value of each ε-jump (``-inf`` where the jump does not exist)."""
        eps = self.tables.eps
        if eps.shape[1] == 0:
            return V.new_empty(self.num_states, eps.shape[0], 0)
        jump = self.gamma * V[:, eps.clamp(min=0)]  # [S, Z, E]
        return torch.where(eps[None] >= 0, jump, torch.full_like(jump, -torch.inf))

    def _moves(self, V: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        """``[S, A, Z]``: the value of each move, what :meth:`_move_q` of :meth:`_after_move` gives, computed in
        state-major layouts (whole rows of ``Z`` values at once), into ``out`` (``[S·A, Z]``) if given."""
        S, Z = V.shape
        cont = self._alive_next * V.gather(1, self._zn_flat).view(S, Z, -1)
        U = (self._z_reward_szk + self.gamma * cont).mul_(self._label_p[:, None, :])
        # One label per state (static labels): the sum over one entry is that entry, bit for bit.
        U = U[..., 0] if U.shape[-1] == 1 else U.sum(-1)  # [S, Z]
        # Into a buffer kept across sweeps: a fresh [S·A, Z] result each sweep costs more in page faults than the
        # product itself on a 300 x 300 map (12 vs 33 ms a sweep, one thread).
        landed = torch.mm(self._succ_matrix, U, out=out)
        if self._world_reward:
            landed.add_(self._r_model_full.view(-1, Z))
        return landed.view(S, self.num_actions, Z)

    def _q_values(self, V: torch.Tensor) -> torch.Tensor:
        return torch.cat([self._moves(V).transpose(1, 2), self._eps_q(V)], dim=-1)

    def _best_value(self, V: torch.Tensor, buffer: torch.Tensor | None = None) -> torch.Tensor:
        """``max_a Q(s, z, a)`` ``[S, Z]``, maxima taken along the contiguous layout (a max is exact in any order)."""
        moves = self._moves(V, buffer)
        best = moves[:, 0].clone()
        for a in range(1, self.num_actions):
            torch.maximum(best, moves[:, a], out=best)
        if self.tables.eps.shape[1]:
            torch.maximum(best, self._eps_q(V).amax(-1), out=best)
        return best

    def _value_iteration(self, tol: float, max_iter: int) -> tuple[torch.Tensor, int]:
        V = torch.zeros(self.num_states, self.tables.num_states, dtype=torch.float64)
        buffer = V.new_empty(self.num_states * self.num_actions, self.tables.num_states)
        for it in range(1, max_iter + 1):
            new = self._best_value(V, buffer)
            delta = (new - V).abs().max().item()
            V = new
            if delta < tol:
                return V, it
        raise RuntimeError(f"value iteration did not converge within {max_iter} sweeps (last change {delta:g}).")

    # ------------------------------------------------------------------ results
    def values(self) -> torch.Tensor:
        """Optimal discounted values ``[S, Z]`` (``Z = Q``, or ``Q * 2**num_sets`` in frontier mode)."""
        return self._values.clone()

    def q_values(self) -> torch.Tensor:
        """Optimal action values ``[S, Z, A + E]`` (ε-jumps that do not exist are ``-inf``)."""
        return self._q.clone()

    def actions(self, moves_only: bool = False) -> torch.Tensor:
        """Greedy action table ``[S, Z]``; ``moves_only`` restricts it to the ``A`` world moves."""
        q = self._q[..., : self.num_actions] if moves_only else self._q
        return q.argmax(-1)

    def initial_distribution(self) -> torch.Tensor:
        """``[S, Z]``: probability of each product state after reset (the automaton reads the first label)."""
        init = torch.zeros(self.num_states, self.tables.num_states, dtype=torch.float64)
        z0 = self.tables.initial[self._label_l]  # [S, K]
        init.scatter_add_(1, z0, self._label_p * self._initial[:, None])
        return init

    def initial_value(self) -> float:
        """Expected optimal discounted return from the initial distribution."""
        return float((self.initial_distribution() * self._values).sum())

    def policy(self, *, moves_only: bool = False, **keys) -> OraclePolicy:
        """A TensorDict policy acting from the privileged ``state`` and ``q`` keys (see :class:`OraclePolicy`)."""
        return OraclePolicy(self.actions(moves_only), num_visited=self.tables.num_visited, **keys)

    def expected(self, steps: int, actions: torch.Tensor | None = None) -> dict[str, float]:
        """Exact expected metrics of a stationary policy over episodes of ``steps`` world moves.

        ε-jumps take no time (the world is held), as in the product env. The start is the reset
        distribution. Without ``actions`` the oracle's own greedy policy is evaluated.

        Args:
            steps: number of world moves per episode.
            actions: long ``[S, Z]`` action table (moves ``0..A-1``, ε-jumps ``A..A+E-1``).

        Returns:
            ``return_mean`` (accumulated undiscounted reward), ``accepting_mean`` (accepting transitions)
            and ``trap_rate`` (probability of entering the rejecting sink), each per episode.
        """
        check_steps(steps, "Oracle.expected")
        actions = self.actions() if actions is None else actions
        z_ids = torch.arange(self.tables.num_states)
        jump = actions >= self.num_actions
        eps_choice = (actions - self.num_actions).clamp(min=0)
        eps = torch.cat([self.tables.eps, self.tables.eps.new_full((len(z_ids), 1), -1)], 1)  # E may be 0
        z_after = torch.where(jump, eps[z_ids[None, :], eps_choice], z_ids[None, :])
        if (z_after < 0).any():
            raise ConfigError("the action table selects an ε-jump that does not exist in that automaton state.")
        s_ids = torch.arange(self.num_states)[:, None]
        move = actions[s_ids, z_after]
        if (move >= self.num_actions).any():
            raise ConfigError("the action table takes two ε-jumps in a row; an ε-jump leads to the deterministic part.")

        not_sink = (~self.tables.sink).to(torch.float64)
        entering_sink = (1.0 - not_sink[self._z_next]) * not_sink[:, None, None]  # [Z, S, K]
        no_world_reward = torch.zeros_like(self._r_model)
        per_step = {
            "return_mean": (self._z_reward, self._r_model),
            "accepting_mean": (self._z_accepting, no_world_reward),
            "trap_rate": (entering_sink, no_world_reward),
        }
        # The policy's successors only: [S, Z, M] next world states and their probabilities.
        succ, succ_p = self._succ[s_ids, move], self._succ_p[s_ids, move]
        init = self.initial_distribution()
        out = {}
        for name, (automaton_part, world_part) in per_step.items():
            immediate = world_part[s_ids, move]
            G = torch.zeros(self.num_states, self.tables.num_states, dtype=torch.float64)
            for _ in range(steps):
                U = self._after_move(G, automaton_part, 1.0)  # [Z, S']
                G = immediate + (U[z_after[..., None], succ] * succ_p).sum(-1)
            out[name] = float((init * G).sum())
        return out

    def rollout(
        self, *, episodes: int, steps: int, seed: int = 0, actions: torch.Tensor | None = None
    ) -> dict[str, float]:
        """Monte-Carlo estimate of :meth:`expected`, sampling the model tensors directly (no TorchRL env).

        Args:
            episodes: number of episodes, simulated as one batch.
            steps: world moves per episode.
            seed: seed of the sampler.
            actions: long ``[S, Z]`` action table; the oracle's own by default.

        Returns:
            ``return_mean``, ``return_std``, ``accepting_mean``, ``trap_rate`` over the episodes.
        """
        actions = self.actions() if actions is None else actions
        gen = torch.Generator().manual_seed(seed)
        t = self.tables
        eps = torch.cat([t.eps, t.eps.new_full((t.num_states, 1), -1)], 1)
        world_rewards = getattr(self.model, "rewards", None)
        arrival_rewards = getattr(self.model, "arrival_rewards", None)
        if world_rewards is not None:
            world_rewards = torch.as_tensor(world_rewards, dtype=torch.float64).expand(
                self.num_states, self.num_actions, self.num_states
            )

        def draw(probs: torch.Tensor) -> torch.Tensor:
            u = torch.rand(probs.shape[0], 1, generator=gen, dtype=probs.dtype)
            return (probs.cumsum(-1) < u * probs.sum(-1, keepdim=True)).sum(-1).clamp(max=probs.shape[-1] - 1)

        # The start by binary search on one cumulative table ([episodes, S] rows would not fit a large world).
        u = torch.rand(episodes, 1, generator=gen, dtype=self._initial.dtype)
        cdf = self._initial.cumsum(-1)
        s = torch.searchsorted(cdf, (u * cdf[-1]).squeeze(-1)).clamp(max=self.num_states - 1)
        z = t.initial[self._label_l[s, draw(self._label_p[s])]]
        alive = torch.ones(episodes, dtype=torch.bool)
        ret = torch.zeros(episodes, dtype=torch.float64)
        acc = torch.zeros(episodes, dtype=torch.float64)
        trapped = torch.zeros(episodes, dtype=torch.bool)
        for _ in range(steps):
            a = actions[s, z]
            jump = a >= self.num_actions
            z = torch.where(jump, eps[z, (a - self.num_actions).clamp(min=0)], z)
            a = actions[s, z]
            m = draw(self._succ_p[s, a])
            s_next = self._succ[s, a, m]
            label = self._label_l[s_next, draw(self._label_p[s_next])]
            z_next = t.next[z, label]
            gain = t.reward[z, label].to(torch.float64)
            if arrival_rewards is not None:
                gain = gain + arrival_rewards[s_next]
            elif world_rewards is not None:
                gain = gain + world_rewards[s, a, s_next]
            ret += alive * gain
            acc += alive * t.accepting[z, label]
            entered = alive & t.sink[z_next] & ~t.sink[z]
            trapped |= entered
            if self.terminate_on_sink:
                alive &= ~entered
            s, z = s_next, z_next
        return {
            "return_mean": float(ret.mean()),
            "return_std": float(ret.std()) if episodes > 1 else 0.0,
            "accepting_mean": float(acc.mean()),
            "trap_rate": float(trapped.double().mean()),
        }


class OraclePolicy(TensorDictModuleBase):
    """Acts from the privileged world state and the automaton state with a precomputed action table.

    Args:
        actions: long ``[S, Z]`` action table (from :meth:`Oracle.actions`).
        num_visited: ``2**num_sets`` in frontier mode (then ``visited_key`` is read), else 1.
        state_key, q_key, visited_key, action_key: tensordict keys.
    """

    def __init__(
        self,
        actions: torch.Tensor,
        *,
        num_visited: int = 1,
        state_key="state",
        q_key="q",
        visited_key="visited",
        action_key="action",
    ) -> None:
        super().__init__()
        self.in_keys = [state_key, q_key] + ([visited_key] if num_visited > 1 else [])
        self.out_keys = [action_key]
        self.num_visited = num_visited
        self.register_buffer("table", actions.clone())

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        visited = tensordict.get(self.in_keys[2]) if self.num_visited > 1 else None
        z = extended_state(tensordict.get(self.in_keys[1]), visited, self.num_visited)
        tensordict.set(self.out_keys[0], self.table[tensordict.get(self.in_keys[0]), z])
        return tensordict
