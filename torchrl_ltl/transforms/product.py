"""LDGBAProduct: a labelled TorchRL env times an LDGBA, the product of the paper, as a transform."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Binary, Categorical, Composite, TensorSpec
from torchrl.envs import EnvBase, Transform

from ..automata import LDGBA, MAX_PROPOSITIONS, LabelProjection, ProductTables, extended_state, product_tables
from ..defaults import DEFAULT_REWARD, DEFAULT_REWARD_MODE
from ..errors import ConfigError, NoParentEnvError, TooManyPropositionsError
from ._aps import read_aps
from ._checks import ROOT_HINT, keep_unreset, positive_int, require, spec_entry

__all__ = ["EPSILON_MODES", "LDGBAProduct"]

#: ``"action"``: ε-jumps are E extra actions after the world's A moves (masked where q has none);
#: ``"random"``: the paper's scheme, the env side jumps at random and the policy sees only the A moves.
EPSILON_MODES = ("action", "random")

# The original (extended) action, kept beside the world action the base env receives.
_RAW_ACTION = "_ldgba_product_action"


class _Tables:
    """Lookup tables of one product on one device. A plain object: ``nn.Module`` attribute access is slow.

    Rows ``z * L + label`` are the moves; with ε actions, rows ``Z * L + z * E + e`` follow: the ε-jumps
    (a masked one is a self-loop). Per row: the successor ``z'``, the flags ``(accepting, z' is the sink)``
    and the reward, so that a step is a handful of gathers whatever the automaton.
    """

    __slots__ = ("next", "flags", "reward", "jumps", "jump_count", "mask", "initial", "labels")
    __slots__ += ("num_labels", "num_eps", "num_visited", "jump_offset")

    def __init__(
        self, tables: ProductTables, num_actions: int, action_eps: bool, labels: torch.Tensor | None, device
    ) -> None:
        num_z, num_labels = tables.next.shape
        has_jump = tables.eps >= 0
        nxt = tables.next.reshape(-1)
        accepting = tables.accepting.reshape(-1)
        reward = tables.reward.reshape(-1)
        if action_eps:
            target = torch.where(has_jump, tables.eps, torch.arange(num_z)[:, None]).reshape(-1)
            nxt = torch.cat([nxt, target])
            accepting = torch.cat([accepting, torch.zeros_like(target, dtype=torch.bool)])
            reward = torch.cat([reward, torch.zeros_like(target, dtype=reward.dtype)])
            mask = torch.cat([torch.ones(num_z, num_actions, dtype=torch.bool), has_jump], 1)
        else:
            mask = torch.ones(num_z, num_actions, dtype=torch.bool)
        self.next = nxt
        self.flags = torch.stack([accepting, tables.sink[nxt]], -1)
        self.reward = reward.unsqueeze(-1)
        self.jumps = tables.eps.reshape(-1)  # left-packed: row z's first jump_count[z] entries are its jumps
        self.jump_count = has_jump.sum(1)
        self.mask = mask
        self.initial = tables.initial
        self.labels = labels
        for name in ("next", "flags", "reward", "jumps", "jump_count", "mask", "initial", "labels"):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, value.to(device))
        self.num_labels = num_labels
        self.num_eps = tables.eps.shape[1]
        self.num_visited = tables.num_visited
        self.jump_offset = num_z * num_labels


def _rows(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``table[index]`` along dim 0, as ``index_select`` (faster than advanced indexing) for any index shape."""
    if index.dim() == 1:
        return table.index_select(0, index)
    return table.index_select(0, index.reshape(-1)).reshape(index.shape + table.shape[1:])  # 0-dim index too


class LDGBAProduct(Transform):
    """The product of a labelled world with an LDGBA: tracks ``q``, adds ε-jump actions, pays on acceptance.

    Each world step reads the label the env emits and moves the automaton, ``q' = delta[q, label]``; the
    reward of the chosen mode for that transition (transition-based acceptance marks, see
    :func:`~torchrl_ltl.automata.product_tables`, shared with the oracle) is **added** to the env's
    reward. At reset the automaton reads the first label: ``q0 = delta[initial, label0]``, no reward.
    Entering the rejecting sink sets ``terminated`` (and ``done``) when ``terminate_on_sink``.

    ε-jumps, ``epsilon="action"`` (default): the action space becomes ``A + E`` (``E = ldgba.num_eps``);
    action ``A + e`` takes q's ``e``-th ε-jump. The transform sets the base env's ``"hold"`` input on
    those rows, so the world does not move (same state, observation, label, clock, env reward 0), only q
    changes. :class:`~torchrl_ltl.envs.PLPOMDPEnv` and :class:`~torchrl_ltl.envs.WarehouseEnv` take that
    input; any other env gets it from :class:`~torchrl_ltl.envs.HoldWrapper` (held rows are not stepped,
    also under ``SerialEnv`` / ``ParallelEnv``). ``("next", "epsilon_step")`` is True there, which tells
    :class:`ObservationWindow` not to push an observation. ``"action_mask"`` allows action ``A + e`` only
    where q has an ``e``-th jump.
    **A masked ε action is a documented self-loop**: the world is held and q stays (an ε-step that
    changes nothing, reward 0); mask-aware policies (see :mod:`torchrl_ltl.modules`) never take one, and
    TorchRL's unmasked random actions (``check_env_specs``, ``init_random_frames``) stay harmless.

    ε-jumps, ``epsilon="random"`` (the paper's scheme): the policy sees only the A moves (mask all
    True). On every step where q has ε-jumps, with probability ``epsilon_prob`` the automaton first takes
    one of them, chosen uniformly, and then reads the step's label: one world step, never held,
    ``epsilon_step`` always False. The draws use torch's global generator (``torch.manual_seed``).

    ``reward_mode="frontier"`` also tracks ``visited`` (long, the bitmask of acceptance sets already
    rewarded in the current round; reset to 0 when every set was seen), so that
    :meth:`~torchrl_ltl.evaluation.Oracle.policy` can act on ``("state", "q", "visited")``.

    All state lives in the tensordict (``q`` and ``visited`` are registered in the observation and state
    specs), so collectors' partial resets, batched envs and replay buffers see consistent data. Called
    offline (with ``aps`` and ``num_actions``), it recomputes the automaton's part of stored transitions,
    see :meth:`forward`.

    Keys (``[*B]`` = the shape of ``label_key``: the env batch, plus the agent dim for per-agent labels):
    reads ``label_key`` long ``[*B]`` (bitmask over the env's propositions, re-indexed to ``ldgba.aps``
    by name), ``action_key`` long ``[*B]`` and the root ``q_key`` (``visited_key``); writes ``q_key``
    ``Categorical(Q)`` and ``action_mask_key`` bool ``[*B, A + E]`` (root and next), ``accepting_key``
    bool ``[*B, 1]`` (the transition carried an acceptance mark; False at reset and on ε-steps),
    ``epsilon_step_key`` bool ``[*B]``, ``visited_key`` ``Categorical(2**num_sets)`` in frontier mode,
    adds to ``reward_key``, ors the root ``"terminated"`` and ``"done"``. Before the base env steps it
    writes ``hold_key`` (and replaces ε actions by move 0, which is held); ``hold_key`` leaves the
    transformed env's input spec, as the product owns it.

    Several agents, one task (e.g. :class:`~torchrl_ltl.envs.WarehouseEnv`): give every key under the
    agent group, ``label_key=("agents", "label")`` ``[N, 2]``, ``action_key=("agents", "action")``,
    ``q_key=("agents", "q")``, ``reward_key=("agents", "reward")`` ``[N, 2, 1]``, ``hold_key=("agents",
    "hold")`` and so on. The one transform then runs one automaton per agent along the agent dim: every
    lookup is elementwise, so agent ``i``'s ``q`` reads only agent ``i``'s labels and actions, and its
    ε-jumps hold only agent ``i``. The done is shared: any agent entering the sink sets the root
    ``"terminated"``. (Agents with different tasks would each need their own product and keys.)
    :func:`~torchrl_ltl.envs.make_warehouse_env` builds this.

    Args:
        ldgba: the task automaton.
        reward: reward of a rewarded automaton transition.
        reward_mode: ``"frontier"`` (default: only for acceptance sets not yet visited this round),
            ``"accepting"`` (every accepting transition, the paper's product reward) or ``"redesign"``
            (only when also ``q' != q``). With one acceptance set ``frontier`` is ``accepting``; with
            several (Spot keeps ``GF(a & F b)`` as one state with two sets) ``accepting`` would pay for
            idling on ``a``. See :func:`~torchrl_ltl.automata.product_tables`.
        epsilon: ``"action"`` or ``"random"`` (see above).
        epsilon_prob: jump probability per step for ``epsilon="random"`` (default 0.05); not accepted
            with ``epsilon="action"``.
        terminate_on_sink: end the episode (``terminated``) when q enters the rejecting sink.
        aps: the env's proposition names in label-bit order. When omitted they are read from a
            :class:`Labeller` before the product, else from the base env (``env.aps``, as
            :class:`~torchrl_ltl.envs.PLPOMDPEnv` has), for ``SerialEnv`` / ``ParallelEnv`` from one worker
            built from their factory.
        num_actions: the env's number of moves A; read from the env's action spec when attached. Give
            it (with ``aps``) to use the transform without an env.
        label_key, action_key, q_key, visited_key, action_mask_key, accepting_key, epsilon_step_key,
            hold_key, reward_key: tensordict keys.

    Raises:
        UnknownPropositionError: a proposition of the automaton that the env does not label.
        TooManyPropositionsError: an automaton over more than 16 propositions.
        ConfigError: an unknown reward or ε mode, a bad ``epsilon_prob``, an env without the keys it needs.

    Examples:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl_ltl.automata import LDGBA
        >>> from torchrl_ltl.envs import PLPOMDPEnv, paper_gridworld
        >>> # FG a | GF b over (a, b): from q0, jump to q1 (stay in a) or to q2 (visit b forever).
        >>> task = LDGBA(["a", "b"], [[0] * 4, [3, 1, 3, 1], [2] * 4, [3] * 4],
        ...              [[0] * 4, [0, 1, 0, 1], [0, 0, 1, 1], [0] * 4], eps=[[1, 2], [], [], []])
        >>> env = TransformedEnv(PLPOMDPEnv(paper_gridworld("goal"), num_envs=3, seed=0), LDGBAProduct(task))
        >>> td = env.reset()
        >>> td["q"].tolist(), td["action_mask"].shape   # 4 moves + 2 ε-jumps
        ([0, 0, 0], torch.Size([3, 6]))
        >>> td["action"] = torch.tensor([5, 4, 0])      # jump to q2, jump to q1, move up
        >>> out = env.step(td)["next"]
        >>> out["q"].tolist(), out["epsilon_step"].tolist()
        ([2, 1, 0], [True, True, False])
        >>> bool((out["state"][:2] == td["state"][:2]).all())   # the world did not move on ε-steps
        True
    """

    #: Its reset state is in the tensordict, row by row: ``RowResetEnv`` may reset the ending rows alone.
    resets_rows = True

    def __init__(
        self,
        ldgba: LDGBA,
        *,
        reward: float = DEFAULT_REWARD,
        reward_mode: str = DEFAULT_REWARD_MODE,
        epsilon: str = "action",
        epsilon_prob: float | None = None,
        terminate_on_sink: bool = True,
        aps: Sequence[str] | None = None,
        num_actions: int | None = None,
        label_key: NestedKey = "label",
        action_key: NestedKey = "action",
        q_key: NestedKey = "q",
        visited_key: NestedKey = "visited",
        action_mask_key: NestedKey = "action_mask",
        accepting_key: NestedKey = "accepting",
        epsilon_step_key: NestedKey = "epsilon_step",
        hold_key: NestedKey = "hold",
        reward_key: NestedKey = "reward",
    ) -> None:
        if not isinstance(ldgba, LDGBA):
            raise ConfigError(f"LDGBAProduct: ldgba must be an LDGBA, got {type(ldgba).__name__}.")
        if len(ldgba.aps) > MAX_PROPOSITIONS:
            raise TooManyPropositionsError(
                f"LDGBAProduct: the automaton has {len(ldgba.aps)} propositions; at most {MAX_PROPOSITIONS} fit "
                "the label lookup tables (2**|AP| columns)."
            )
        if epsilon not in EPSILON_MODES:
            raise ConfigError(f"LDGBAProduct: epsilon={epsilon!r} is not one of {list(EPSILON_MODES)}.")
        if epsilon == "action" and epsilon_prob is not None:
            raise ConfigError(
                f"LDGBAProduct: epsilon_prob={epsilon_prob!r} applies only to epsilon='random'; with "
                "epsilon='action' the policy chooses the ε-jumps. Drop epsilon_prob or set epsilon='random'."
            )
        if epsilon_prob is None:
            epsilon_prob = 0.05
        if isinstance(epsilon_prob, bool) or not isinstance(epsilon_prob, (int, float)) or not 0 <= epsilon_prob <= 1:
            raise ConfigError(f"LDGBAProduct: epsilon_prob must be a probability in [0, 1], got {epsilon_prob!r}.")
        if isinstance(reward, bool) or not isinstance(reward, (int, float)) or not torch.isfinite(torch.tensor(reward)):
            raise ConfigError(f"LDGBAProduct: reward must be a finite number, got {reward!r}.")
        if not isinstance(terminate_on_sink, bool):
            raise ConfigError(f"LDGBAProduct: terminate_on_sink must be a bool, got {terminate_on_sink!r}.")
        self.tables = product_tables(ldgba, reward=float(reward), reward_mode=reward_mode)
        frontier = self.tables.num_visited > 1
        out_keys = [q_key, action_mask_key, accepting_key, epsilon_step_key] + ([visited_key] if frontier else [])
        super().__init__(in_keys=[label_key], out_keys=out_keys)
        self.ldgba = ldgba
        self.reward = float(reward)
        self.reward_mode = reward_mode
        self.epsilon = epsilon
        self.epsilon_prob = float(epsilon_prob)
        self.terminate_on_sink = terminate_on_sink
        self._terminates = terminate_on_sink and ldgba.sink is not None
        self.label_key, self.action_key, self.reward_key, self.hold_key = label_key, action_key, reward_key, hold_key
        self.q_key, self.visited_key, self.action_mask_key = q_key, visited_key, action_mask_key
        self.accepting_key, self.epsilon_step_key = accepting_key, epsilon_step_key
        self._given_aps = None if aps is None else tuple(aps)
        if num_actions is not None:
            positive_int("num_actions", num_actions, "LDGBAProduct")
        self._given_num_actions = num_actions
        self.__dict__["_t"] = None
        self.__dict__["_num_actions"] = None
        self.__dict__["_built_for_env"] = False
        if self._given_aps is not None:
            LabelProjection(self._given_aps, ldgba.aps)  # fail at construction on a missing proposition
            if num_actions is not None:
                self._build(num_actions, self._given_aps, torch.device("cpu"))

    # ------------------------------------------------------------------ sizes
    @property
    def num_eps_actions(self) -> int:
        """``E``: ε-jump actions added after the moves (0 with ``epsilon="random"``)."""
        return self.tables.eps.shape[1] if self.epsilon == "action" else 0

    @property
    def num_actions(self) -> int | None:
        """``A``: the world's moves (None until the transform has seen its env or was given ``num_actions``)."""
        return self.__dict__["_num_actions"]

    # ------------------------------------------------------------------ setup
    def _build(self, num_actions: int, world_aps: Sequence[str], device: torch.device) -> None:
        if len(world_aps) > MAX_PROPOSITIONS:
            raise TooManyPropositionsError(
                f"LDGBAProduct: the env labels {len(world_aps)} propositions; at most {MAX_PROPOSITIONS} fit the "
                "label lookup table."
            )
        projection = LabelProjection(world_aps, self.ldgba.aps)
        labels = None if projection.identity else projection(torch.arange(2 ** len(world_aps)))
        self.__dict__["_t"] = _Tables(self.tables, num_actions, self.epsilon == "action", labels, device)
        self.__dict__["_num_actions"] = num_actions

    def _world_aps(self, parent: EnvBase) -> tuple[str, ...]:
        if self._given_aps is not None:
            return self._given_aps
        aps = read_aps(parent, self.label_key)
        if aps is None:
            raise ConfigError(
                f"LDGBAProduct: cannot read the proposition names of {self.label_key!r} from "
                f"{type(parent.base_env).__name__}; put a Labeller(fn, aps=[...]) before the product, or pass "
                "aps=... (the env's proposition names in label-bit order, e.g. model.aps)."
            )
        return aps

    def _setup(self) -> None:
        parent = self.parent
        if parent is None:
            if self.__dict__["_t"] is None:
                raise NoParentEnvError(
                    "LDGBAProduct: not attached to an env, so it cannot read the moves and propositions; attach it "
                    "with TransformedEnv(env, LDGBAProduct(...)) or pass aps=[...] and num_actions=A."
                )
            return
        action_spec = spec_entry(parent.full_action_spec, self.action_key, "LDGBAProduct", "the world's moves")
        if not isinstance(action_spec, Categorical):
            raise ConfigError(
                f"LDGBAProduct: the env's {self.action_key!r} must have a Categorical spec (integer moves), "
                f"got {type(action_spec).__name__}; for gymnasium envs pass categorical_action_encoding=True to "
                "GymEnv / GymWrapper."
            )
        num_actions = int(action_spec.space.n)
        if self._given_num_actions is not None and self._given_num_actions != num_actions:
            raise ConfigError(
                f"LDGBAProduct: num_actions={self._given_num_actions} but the env has {num_actions} actions."
            )
        label_spec = spec_entry(parent.full_observation_spec, self.label_key, "LDGBAProduct", "the label bitmask")
        if label_spec.shape != action_spec.shape:
            raise ConfigError(
                f"LDGBAProduct: the env's {self.label_key!r} has shape {list(label_spec.shape)} but its "
                f"{self.action_key!r} has shape {list(action_spec.shape)}: each automaton reads the label of the "
                "agent that acts, so they must agree (per-agent keys: both under the agent group, e.g. "
                "('agents', 'label') and ('agents', 'action'))."
            )
        if self.num_eps_actions and self.hold_key not in parent.full_state_spec.keys(True, True):
            raise ConfigError(
                f"LDGBAProduct: epsilon='action' with {self.num_eps_actions} ε-jumps needs an env that accepts a "
                f"{self.hold_key!r} input (hold the world while q jumps), as PLPOMDPEnv does; "
                f"{type(parent.base_env).__name__} has none. Wrap it: TransformedEnv(HoldWrapper(env), ...) "
                "(torchrl_ltl.envs.HoldWrapper), or use epsilon='random'."
            )
        self._build(num_actions, self._world_aps(parent), parent.device or torch.device("cpu"))
        self.__dict__["_built_for_env"] = True

    def _specs(self, shape: torch.Size, device) -> tuple[dict[NestedKey, TensorSpec], dict[NestedKey, TensorSpec]]:
        """``(state specs, output-only specs)`` for a batch shape."""
        t = self.tables
        n = self.num_actions + self.num_eps_actions
        specs = {self.q_key: Categorical(self.ldgba.num_states, shape=shape, device=device)}
        if t.num_visited > 1:
            specs[self.visited_key] = Categorical(t.num_visited, shape=shape, device=device)
        return specs, {
            self.action_mask_key: Binary(n=n, shape=(*shape, n), device=device, dtype=torch.bool),
            self.accepting_key: Categorical(2, shape=(*shape, 1), device=device, dtype=torch.bool),
            self.epsilon_step_key: Categorical(2, shape=shape, device=device, dtype=torch.bool),
        }

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        self._setup()
        # One automaton per label entry: [*B] for one agent, [*B, agents] for per-agent labels.
        state, outputs = self._specs(observation_spec[self.label_key].shape, observation_spec.device)
        for key, spec in {**state, **outputs}.items():
            observation_spec[key] = spec
        return observation_spec

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        self._setup()
        input_spec = input_spec.clone()
        action_spec = input_spec["full_action_spec", self.action_key]
        input_spec["full_action_spec", self.action_key] = Categorical(
            self.num_actions + self.num_eps_actions,
            shape=action_spec.shape,
            device=action_spec.device,
            dtype=action_spec.dtype,
        )
        state_spec = input_spec["full_state_spec"]
        if self.hold_key in state_spec.keys(True, True):
            del state_spec[self.hold_key]
        state, _ = self._specs(action_spec.shape, state_spec.device)  # the label's shape (checked in _setup)
        for key, spec in state.items():
            state_spec[key] = spec
        return input_spec

    # ------------------------------------------------------------------ data
    def _labels(self, labels: torch.Tensor) -> torch.Tensor:
        table = self._t.labels
        return labels if table is None else _rows(table, labels)

    def _write(self, out: TensorDictBase, z: torch.Tensor) -> None:
        """Writes q (and visited) and the action mask of extended states ``z``."""
        t = self._t
        if t.num_visited > 1:
            out.set(self.q_key, torch.div(z, t.num_visited, rounding_mode="floor"))
            out.set(self.visited_key, z % t.num_visited)
        else:
            out.set(self.q_key, z)
        out.set(self.action_mask_key, _rows(t.mask, z))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        if not self.__dict__["_built_for_env"]:  # the env's specs may not have been computed yet
            self._setup()
        t = self._t
        labels = require(tensordict_reset, self.label_key, "LDGBAProduct", "the label bitmask")
        z0 = _rows(t.initial, self._labels(labels))
        if t.num_visited > 1:
            q = keep_unreset(tensordict, self.q_key, torch.div(z0, t.num_visited, rounding_mode="floor"))
            z0 = extended_state(q, keep_unreset(tensordict, self.visited_key, torch.zeros_like(z0)), t.num_visited)
        else:
            z0 = keep_unreset(tensordict, self.q_key, z0)
        self._write(tensordict_reset, z0)
        shape, device = z0.shape, z0.device
        tensordict_reset.set(self.accepting_key, torch.zeros((*shape, 1), dtype=torch.bool, device=device))
        tensordict_reset.set(self.epsilon_step_key, torch.zeros(shape, dtype=torch.bool, device=device))
        return tensordict_reset

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not self.num_eps_actions:
            return tensordict
        action = tensordict.get(self.action_key)
        num_actions, total = self.num_actions, self.num_actions + self.num_eps_actions
        low, high = torch.aminmax(action)
        if low.item() < 0 or high.item() >= total:
            bad = action[(action < 0) | (action >= total)][:5].tolist()
            raise ConfigError(
                f"actions {bad} are out of range: this product has {num_actions} moves and "
                f"{self.num_eps_actions} ε-jumps, ids 0..{total - 1}."
            )
        jump = action >= num_actions
        tensordict.set(_RAW_ACTION, action)
        tensordict.set(self.action_key, action.masked_fill(jump, 0))
        tensordict.set(self.hold_key, jump)
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        t = self._t
        q = require(tensordict, self.q_key, "LDGBAProduct", ROOT_HINT)
        visited = require(tensordict, self.visited_key, "LDGBAProduct", ROOT_HINT) if t.num_visited > 1 else None
        z = extended_state(q, visited, t.num_visited)
        if t.num_eps and self.epsilon == "random":
            z = self._random_jump(z)
        row = torch.add(self._labels(next_tensordict.get(self.label_key)), z, alpha=t.num_labels)  # z * L + label
        num_eps_actions = self.num_eps_actions
        if num_eps_actions:
            action = tensordict.get(_RAW_ACTION, None)
            if action is None:  # called without the inverse pass (not through TransformedEnv.step)
                action = tensordict.get(self.action_key)
            jump = action >= self.num_actions
            e = (action - self.num_actions).clamp_(0, t.num_eps - 1)
            row = torch.where(jump, e.add_(z, alpha=t.num_eps).add_(t.jump_offset), row)
        else:
            jump = torch.zeros_like(z, dtype=torch.bool)
        flags = _rows(t.flags, row)
        self._write(next_tensordict, _rows(t.next, row))
        next_tensordict.set(self.accepting_key, flags.narrow(-1, 0, 1))
        next_tensordict.set(self.epsilon_step_key, jump)
        reward = _rows(t.reward, row)
        previous = next_tensordict.get(self.reward_key, None)
        next_tensordict.set(self.reward_key, reward if previous is None else previous + reward)
        if self._terminates:
            sink = flags.narrow(-1, 1, 1)
            terminated = next_tensordict.get("terminated", None)
            if terminated is None:  # offline, on a transition stored without done flags
                terminated = torch.zeros_like(sink)
                next_tensordict.set("done", terminated)
            if sink.dim() > terminated.dim():  # per-agent automata, one shared done: any agent's sink ends it
                sink = sink.flatten(terminated.dim() - 1).any(-1, keepdim=True)
            next_tensordict.set("terminated", terminated | sink)
            next_tensordict.set("done", next_tensordict.get("done") | sink)
        return next_tensordict

    def _random_jump(self, z: torch.Tensor) -> torch.Tensor:
        """With probability ``epsilon_prob``, where q has ε-jumps, one of them chosen uniformly."""
        t = self._t
        count = t.jump_count[z]
        u = torch.rand((2, *z.shape), device=z.device)
        jump = (u[0] < self.epsilon_prob) & (count > 0)
        if not jump.any():
            return z
        e = (u[1] * count).long().clamp_(0, t.num_eps - 1)
        return torch.where(jump, t.jumps.take(z * t.num_eps + e), z)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Offline: the automaton's part of a stored transition, or of a first step when there is no ``"next"``.

        Without ``"next"``, writes the reset outputs (``q0`` from the root label). With it, reads the root
        ``q`` (computed from the root label when missing), the action and ``("next", label_key)`` and writes
        the step outputs into ``"next"``, adding the automaton reward to ``("next", reward_key)`` (taken as 0
        when missing). Needs an env or ``aps=`` and ``num_actions=``.
        """
        if self.__dict__["_t"] is None:
            self._setup()
        next_tensordict = tensordict.get("next", None)
        if next_tensordict is None or self.q_key not in tensordict.keys(True, True):
            self._reset(tensordict.empty(), tensordict)
        if next_tensordict is not None:
            tensordict.set("next", self._step(tensordict, next_tensordict))
        return tensordict

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(num_states={self.ldgba.num_states}, aps={list(self.ldgba.aps)}, "
            f"reward={self.reward}, reward_mode={self.reward_mode!r}, epsilon={self.epsilon!r}, "
            f"num_eps_actions={self.num_eps_actions})"
        )
