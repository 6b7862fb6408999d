"""Builders of the Q-networks, of a ``QValueActor`` wired to the product env, and of its ε-greedy module."""

from __future__ import annotations

from typing import Literal

import torch
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Bounded, Categorical, Composite, OneHot, TensorSpec
from torchrl.envs import EnvBase
from torchrl.modules import EGreedyModule, QValueActor, QValueModule

from ..errors import ConfigError
from ._checks import positive_int
from .baselines import CNNQNet, LSTMQNet, MLPQNet
from .belief_qmdp import BeliefQMDPNet, make_belief_qmdp_net
from .dual_lstm import DualLSTMQNet
from .feature_lookup import FeatureLookup
from .recurrent_q_net import MEMORY_KEYS, RecurrentQNet

__all__ = [
    "Q_NET_KINDS",
    "HISTORY_KEYS",
    "HISTORY_READERS",
    "PRIVILEGED_KEYS",
    "make_q_net",
    "make_q_actor",
    "make_state_q_actor",
    "make_egreedy_module",
]

Q_NET_KINDS: dict[str, type[nn.Module]] = {
    "dual_lstm": DualLSTMQNet,
    "lstm": LSTMQNet,
    "cnn": CNNQNet,
    "mlp": MLPQNet,
    "recurrent": RecurrentQNet,
    "belief_qmdp": BeliefQMDPNet,
}
"""Network kinds understood by :func:`make_q_actor` (all but ``"recurrent"``, a tensordict module with a memory
carried across steps, and ``"belief_qmdp"``, which reads the env's state and automaton specs, also by
:func:`make_q_net`)."""

HISTORY_READERS = ("dual_lstm", "recurrent", "belief_qmdp")
"""The kinds that read a history beside the observation window."""

HISTORY_KEYS: dict[str, str] = {"q": "q_history", "label": "label_history"}
"""Default tensordict key of each history kind."""

PRIVILEGED_KEYS: dict[str, str] = {"state": "state", "q": "q", "visited": "visited"}
"""Keys of the product state that ``"belief_qmdp"``'s fully observable Q-network reads: the world state (privileged:
replayed transitions only), the automaton state and its visited-sets bitmask (frontier mode)."""


def _check_kind(kind: object) -> str:
    if kind not in Q_NET_KINDS:
        raise ConfigError(f"unknown Q-network kind {kind!r}; choose one of {sorted(Q_NET_KINDS)}.")
    return kind  # type: ignore[return-value]


def make_q_net(
    kind: str,
    *,
    feature_dim: int,
    num_actions: int,
    window_length: int | None = None,
    history_vocab: int | None = None,
    history_length: int | None = None,
    **net_kwargs,
) -> nn.Module:
    """Builds one of the Q-networks of :data:`Q_NET_KINDS` (plain ``nn.Module``, tensors in, tensors out).

    Args:
        kind (str): ``"dual_lstm"``, ``"lstm"``, ``"cnn"`` or ``"mlp"``.

    Keyword Args:
        feature_dim (int): F, features per observation.
        num_actions (int): number of Q-values (``A + E``).
        window_length (int, optional): W = j + 1; required by ``"cnn"`` and ``"mlp"``.
        history_vocab (int, optional): required by ``"dual_lstm"``, rejected by the others.
        history_length (int, optional): k; only for ``"dual_lstm"``.
        **net_kwargs: passed to the network class (e.g. ``history_encoding="embedding"``).

    Examples:
        >>> net = make_q_net("dual_lstm", feature_dim=20, num_actions=4, history_vocab=3, history_encoding="embedding")
        >>> type(net).__name__, net.history_encoder.encoding
        ('DualLSTMQNet', 'embedding')
    """
    kind = _check_kind(kind)
    if kind == "recurrent":
        raise ConfigError(
            "make_q_net('recurrent'): the recurrent network reads and writes its memory state in the tensordict; "
            "build it with make_q_actor('recurrent', env)."
        )
    if kind == "belief_qmdp":
        raise ConfigError(
            "make_q_net('belief_qmdp'): its sizes come from the env's state and automaton specs; build it with "
            "make_q_actor('belief_qmdp', env)."
        )
    if kind == "dual_lstm":
        _require_history_vocab("make_q_net", kind, history_vocab)
        return DualLSTMQNet(
            feature_dim,
            num_actions,
            history_vocab,
            window_length=window_length,
            history_length=history_length,
            **net_kwargs,
        )
    for name, value in (("history_vocab", history_vocab), ("history_length", history_length)):
        if value is not None:
            raise ConfigError(
                f"make_q_net({kind!r}): {name}={value!r} given, but {kind!r} reads only the observation window; "
                "use kind='dual_lstm' for a history input."
            )
    if kind == "lstm":
        return LSTMQNet(feature_dim, num_actions, window_length=window_length, **net_kwargs)
    if window_length is None:
        raise ConfigError(f"make_q_net({kind!r}): window_length is required (its input size depends on it).")
    return Q_NET_KINDS[kind](feature_dim, num_actions, window_length=window_length, **net_kwargs)


def _require_history_vocab(caller: str, kind: str, history_vocab: int | None) -> None:
    if history_vocab is None:
        raise ConfigError(
            f"{caller}({kind!r}): history_vocab is required: ldgba.num_states for a q history, "
            "2 ** len(aps) for a label history."
        )


def _merge(name: str, given: int | None, from_env: int | None) -> int | None:
    """A value the user passed must agree with the env's specs; otherwise the env's value is used."""
    if given is not None and from_env is not None and given != from_env:
        raise ConfigError(f"{name}={given!r} does not match the env's specs, which give {from_env!r}.")
    return from_env if given is None else given


def _spec_entry(spec: Composite, key: NestedKey, what: str) -> TensorSpec:
    if key not in spec.keys(True):
        raise ConfigError(
            f"the env has no {key!r} ({what}) in its observation spec; keys present: "
            f"{sorted(str(k) for k in spec.keys(True, True))}."
        )
    return spec[key]


def _vocab_from_spec(spec: TensorSpec) -> int | None:
    """Vocabulary size from an integer history spec (Bounded high + 1, or Categorical n); None if unknown."""
    if isinstance(spec, Categorical):
        return spec.space.n
    if isinstance(spec, Bounded) and not spec.dtype.is_floating_point:
        return int(spec.space.high.max()) + 1
    return None


def _action_count(action_spec: TensorSpec) -> int:
    if isinstance(action_spec, Categorical) and action_spec.shape == torch.Size([]):
        return action_spec.space.n
    if isinstance(action_spec, OneHot) and action_spec.ndim == 1:
        return action_spec.space.n
    raise ConfigError(
        f"action_spec must be an unbatched Categorical (shape []) or OneHot (shape [n]) spec, got {action_spec}; "
        "pass env.full_action_spec_unbatched['action']."
    )


def make_q_actor(
    kind: str,
    env: EnvBase | None = None,
    *,
    feature_dim: int | None = None,
    window_length: int | None = None,
    num_actions: int | None = None,
    action_spec: TensorSpec | None = None,
    history: Literal["auto", "q", "label"] | None = "auto",
    history_vocab: int | None = None,
    history_length: int | None = None,
    observation_key: NestedKey | None = None,
    observation_features: torch.Tensor | None = None,
    history_key: NestedKey | None = None,
    action_mask_key: NestedKey | None = "action_mask",
    action_value_key: NestedKey = "action_value",
    **net_kwargs,
) -> QValueActor:
    """Builds a :class:`~torchrl.modules.QValueActor` around a Q-network, reading sizes from an env's specs.

    With ``env``, the window length and feature dim come from ``observation_spec[observation_key]``
    (``[W, F]`` per env; ``[W]`` for a window of observation ids, with ``observation_features``), the
    action spec from ``env.full_action_spec_unbatched["action"]``, the history key, length, vocabulary
    and padding id from the observation spec (an integer ``Bounded`` history spec gives vocabulary
    ``high + 1`` and, when ``low < 0``, the padding id ``low``; a ``Categorical`` one gives vocabulary
    ``n``). Anything also passed explicitly must agree with the specs. Without ``env``
    pass the sizes.

    The actor reads ``observation_key`` (and ``history_key``), writes ``action_value_key`` [*B, n],
    ``"action"`` and ``"chosen_action_value"``. With ``action_mask_key`` set, :class:`QValueModule` replaces
    the Q-values of masked actions by the dtype's most negative finite value *before* the argmax and
    writes these masked values to ``action_value_key``: the greedy action is never masked and, in
    :class:`~torchrl.objectives.DQNLoss`, the bootstrap ``max_a' Q(s', a')`` ranges over allowed actions
    only (also with ``double_dqn``), so the target stays finite. Two conditions make the loss finite:
    every row allows at least one action (moving actions always are in the product), and the replay
    buffer holds only allowed actions (true with :func:`make_egreedy_module`; not with the collector's
    ``init_random_frames``, which ignores the mask).

    Args:
        kind (str): ``"dual_lstm"``, ``"recurrent"`` (:class:`RecurrentQNet`: the env needs ``InitTracker`` and
            its primer, see :func:`~torchrl_ltl.envs.make_product_env`'s ``memory``), ``"lstm"``, ``"cnn"`` or
            ``"mlp"`` (:data:`Q_NET_KINDS`).
        env (EnvBase, optional): the (transformed) product env whose specs give the sizes.

    Keyword Args:
        feature_dim (int, optional): F.
        window_length (int, optional): W = j + 1 (required by ``"cnn"`` / ``"mlp"`` without env).
        num_actions (int, optional): ``A + E``; or pass ``action_spec``.
        action_spec (TensorSpec, optional): unbatched ``Categorical`` (or ``OneHot``) action spec.
        history (str, optional): ``"q"`` (automaton states), ``"label"`` (label bitmasks), ``None`` (no
            history: the baselines) or ``"auto"`` (default): for ``"dual_lstm"`` the one of
            ``"q_history"`` / ``"label_history"`` the env emits, for the baselines ``None``.
        history_vocab (int, optional): ``ldgba.num_states`` (q) or ``2 ** len(aps)`` (label).
        history_length (int, optional): k.
        observation_key (NestedKey, optional): window key. Defaults to ``"observation_window"``, or
            ``"observation_index_window"`` with ``observation_features``.
        observation_features (torch.Tensor, optional): the world's feature table ``[O, F]``
            (``model.features``) for a window of observation ids (``make_product_env(...,
            window_of="observation_index")``): the network is wrapped in :class:`FeatureLookup`, so it sees
            the features; ``feature_dim`` is the table's ``F``.
        history_key (NestedKey, optional): history key; defaults to :data:`HISTORY_KEYS` ``[history]``.
        action_mask_key (NestedKey, optional): bool ``[*B, n]`` mask key; None for no mask.
        action_value_key (NestedKey): where the Q-values go. Defaults to ``"action_value"``.
        **net_kwargs: passed to the network class (e.g. ``history_encoding="embedding"``, ``pad_value``).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> actor = make_q_actor("dual_lstm", feature_dim=20, window_length=5, num_actions=6,
        ...                      history="q", history_vocab=3, history_length=3)
        >>> td = TensorDict({
        ...     "observation_window": torch.rand(4, 5, 20),
        ...     "q_history": torch.tensor([-1, -1, 0]).expand(4, 3),
        ...     "action_mask": torch.tensor([True] * 4 + [False, True]).expand(4, 6),
        ... }, batch_size=[4])
        >>> actor(td)["action"].shape
        torch.Size([4])
        >>> bool((actor(td)["action"] != 4).all())  # action 4 is masked
        True
    """
    kind = _check_kind(kind)
    if history not in ("auto", "q", "label", None):
        raise ConfigError(f"history must be 'auto', 'q', 'label' or None, got {history!r}.")
    wants_history = kind in HISTORY_READERS
    if not wants_history:
        if history not in ("auto", None) or history_key is not None:
            given = f"history={history!r}" if history_key is None else f"history_key={history_key!r}"
            raise ConfigError(
                f"{given} given, but {kind!r} reads only the observation window; use kind='dual_lstm' or history=None."
            )
    elif history is None:
        raise ConfigError(f"kind={kind!r} needs a history: pass history='q', 'label' or 'auto' (from the env).")

    if observation_features is not None:
        if not isinstance(observation_features, torch.Tensor) or observation_features.dim() != 2:
            raise ConfigError(
                "observation_features must be the world's [num_observations, F] feature table (model.features), "
                f"got {observation_features!r:.80}."
            )
        feature_dim = _merge("feature_dim", feature_dim, observation_features.shape[1])
    if observation_key is None:
        observation_key = "observation_window" if observation_features is None else "observation_index_window"
    if env is not None:
        observation_spec = env.full_observation_spec_unbatched
        window_spec = _spec_entry(observation_spec, observation_key, "observation window")
        if observation_features is None:
            if window_spec.ndim < 2:
                raise ConfigError(
                    f"the env's {observation_key!r} spec has shape {window_spec.shape}, expected [W, F]; for a "
                    "window of observation ids pass observation_features=model.features."
                )
            window_length = _merge("window_length", window_length, window_spec.shape[-2])
            feature_dim = _merge("feature_dim", feature_dim, window_spec.shape[-1])
        else:
            ids = _vocab_from_spec(window_spec)
            if window_spec.ndim < 1 or window_spec.dtype.is_floating_point or ids is None:
                raise ConfigError(
                    f"observation_features given, but the env's {observation_key!r} spec is {window_spec}; it "
                    "must be a window of observation ids, long [W] (make_product_env(..., "
                    "window_of='observation_index')), or drop observation_features."
                )
            if ids > observation_features.shape[0]:
                raise ConfigError(
                    f"the env's {observation_key!r} holds ids up to {ids - 1}, but observation_features has "
                    f"{observation_features.shape[0]} rows; pass the same world's model.features."
                )
            window_length = _merge("window_length", window_length, window_spec.shape[-1])
        env_action_spec = env.full_action_spec_unbatched["action"]
        if action_spec is not None and _action_count(action_spec) != _action_count(env_action_spec):
            raise ConfigError(f"action_spec {action_spec} does not match the env's action spec {env_action_spec}.")
        action_spec = env_action_spec if action_spec is None else action_spec
        if wants_history:
            history_key = _history_key_from_env(observation_spec, history, history_key)
            history_spec = _spec_entry(observation_spec, history_key, "history")
            history_length = _merge("history_length", history_length, history_spec.shape[-1])
            env_vocab = _vocab_from_spec(history_spec)
            if env_vocab is None and history_vocab is None:
                raise ConfigError(
                    f"cannot read the vocabulary from the env's {history_key!r} spec {history_spec}; pass "
                    "history_vocab (ldgba.num_states for q, 2 ** len(aps) for labels)."
                )
            history_vocab = _merge("history_vocab", history_vocab, env_vocab)
            if isinstance(history_spec, Bounded) and int(history_spec.space.low.min()) < 0:
                # The spec's negative lower bound is the transform's padding id.
                _merge("pad_value", net_kwargs.get("pad_value", -1), int(history_spec.space.low.min()))
        if action_mask_key is not None:
            mask_spec = _spec_entry(observation_spec, action_mask_key, "action mask; pass action_mask_key=None")
            if mask_spec.shape[-1:] != torch.Size([_action_count(action_spec)]):
                raise ConfigError(
                    f"the env's {action_mask_key!r} spec has shape {mask_spec.shape} but the action spec has "
                    f"{_action_count(action_spec)} actions."
                )

    if feature_dim is None:
        raise ConfigError("feature_dim is required without an env (the last dim of the observation window).")
    if action_spec is None:
        if num_actions is None:
            raise ConfigError("pass num_actions (A + E) or action_spec (or an env).")
        action_spec = Categorical(positive_int("num_actions", num_actions, "make_q_actor"))
    num_actions = _merge("num_actions", num_actions, _action_count(action_spec))
    in_keys: list[NestedKey] = [observation_key]
    if wants_history:
        if history_key is None:
            if history == "auto":
                raise ConfigError("history='auto' needs an env; without one pass history='q' or 'label'.")
            history_key = HISTORY_KEYS[history]
        in_keys.append(history_key)
    if kind == "recurrent":
        _require_history_vocab("make_q_actor", kind, history_vocab)
        if env is not None:
            present = env.full_observation_spec_unbatched.keys()
            missing = [key for key in ("is_init", *MEMORY_KEYS) if key not in present]
            if missing:
                raise ConfigError(
                    f"kind='recurrent' carries its memory in the env's tensordicts, but the env has no {missing}: "
                    "build it with make_product_env(..., memory=(memory_layers, memory_hidden)) (InitTracker and "
                    "the primer)."
                )
        module = RecurrentQNet(
            feature_dim,
            num_actions,
            history_vocab,
            in_keys=in_keys,
            action_value_key=action_value_key,
            observation_features=observation_features,
            window_length=window_length,
            history_length=history_length,
            **net_kwargs,
        )
        return QValueActor(module, spec=action_spec, action_mask_key=action_mask_key, action_value_key=action_value_key)

    if kind == "belief_qmdp":
        _require_history_vocab("make_q_actor", kind, history_vocab)
        return _belief_qmdp_actor(
            env,
            in_keys,
            feature_dim=feature_dim,
            num_actions=num_actions,
            history_vocab=history_vocab,
            window_length=window_length,
            history_length=history_length,
            observation_features=observation_features,
            action_spec=action_spec,
            action_mask_key=action_mask_key,
            action_value_key=action_value_key,
            **net_kwargs,
        )
    net = make_q_net(
        kind,
        feature_dim=feature_dim,
        num_actions=num_actions,
        window_length=window_length,
        history_vocab=history_vocab,
        history_length=history_length,
        **net_kwargs,
    )
    if observation_features is not None:
        net = FeatureLookup(observation_features, net)
    return QValueActor(
        net,
        in_keys=in_keys,
        spec=action_spec,
        action_mask_key=action_mask_key,
        action_value_key=action_value_key,
    )


def _belief_qmdp_actor(
    env: EnvBase | None,
    in_keys: list[NestedKey],
    *,
    action_spec: TensorSpec,
    action_mask_key: NestedKey | None,
    action_value_key: NestedKey,
    num_states: int | None = None,
    num_q: int | None = None,
    num_visited: int | None = None,
    **net_kwargs,
) -> QValueActor:
    """``make_q_actor("belief_qmdp", ...)``: the state and automaton sizes from the env's specs."""
    if env is not None:
        spec = env.full_observation_spec_unbatched
        states = _spec_entry(spec, PRIVILEGED_KEYS["state"], "world state")
        num_states = _merge("num_states", num_states, _vocab_from_spec(states))
        num_q = _merge("num_q", num_q, _vocab_from_spec(_spec_entry(spec, PRIVILEGED_KEYS["q"], "automaton state")))
        visited = PRIVILEGED_KEYS["visited"]
        from_env = _vocab_from_spec(spec[visited]) if visited in spec.keys() else 1  # no visited mask: 1
        num_visited = _merge("num_visited", num_visited, from_env)
    for name, value in (("num_states", num_states), ("num_q", num_q)):
        if value is None:
            raise ConfigError(f"make_q_actor('belief_qmdp'): pass {name} (or an env whose specs give it).")
    num_visited = 1 if num_visited is None else num_visited
    net = make_belief_qmdp_net(num_states=num_states, num_q=num_q, num_visited=num_visited, **net_kwargs)
    automaton_keys = [PRIVILEGED_KEYS["q"]] + ([PRIVILEGED_KEYS["visited"]] if num_visited > 1 else [])
    return QValueActor(
        net,
        in_keys=[*in_keys, *automaton_keys],
        spec=action_spec,
        action_mask_key=action_mask_key,
        action_value_key=action_value_key,
    )


def make_state_q_actor(actor: QValueActor) -> QValueActor:
    """The Q-value actor of a ``"belief_qmdp"`` actor's fully observable Q-network, on the privileged state.

    It shares the network (its parameters are the belief actor's ``state_q``), reads ``"state"`` and the
    automaton keys and masks as ``actor`` does: the network that DQN learns from replayed transitions.

    Examples:
        >>> from torchrl_ltl.envs import make_product_env, paper_gridworld
        >>> env = make_product_env(paper_gridworld("task"), "GF(a & F b) & G !c", num_envs=2, seed=0)
        >>> state_actor = make_state_q_actor(make_q_actor("belief_qmdp", env))
        >>> state_actor.in_keys[0], state_actor(env.reset())["action_value"].shape
        ('state', torch.Size([2, 4]))
    """
    net = getattr(actor.module[0], "module", None) if isinstance(actor, QValueActor) else None
    if not isinstance(net, BeliefQMDPNet):
        raise ConfigError(
            f"make_state_q_actor needs a make_q_actor('belief_qmdp', ...) actor, got {type(net or actor).__name__}."
        )
    q_module = next(m for m in actor.modules() if isinstance(m, QValueModule))
    automaton_keys = actor.module[0].in_keys[2:]
    return QValueActor(
        net.state_q,
        in_keys=[PRIVILEGED_KEYS["state"], *automaton_keys],
        spec=q_module.spec[q_module.out_keys[0]].clone(),
        action_mask_key=q_module.action_mask_key,
        action_value_key=q_module.out_keys[1],
    )


def _history_key_from_env(observation_spec: Composite, history: str, history_key: NestedKey | None) -> NestedKey:
    """The explicit key, else the default key of ``history``, else ('auto') the one history key the env emits."""
    if history_key is not None:
        return history_key
    if history != "auto":
        return HISTORY_KEYS[history]
    present = [key for key in HISTORY_KEYS.values() if key in observation_spec.keys(True)]
    if len(present) != 1:
        raise ConfigError(
            f"history='auto' needs exactly one of {sorted(HISTORY_KEYS.values())} in the env's observation spec, "
            f"found {present}; pass history='q' or 'label'."
        )
    return present[0]


def make_egreedy_module(
    actor: QValueActor,
    *,
    eps_init: float = 1.0,
    eps_end: float = 0.05,
    annealing_num_steps: int = 10_000,
) -> EGreedyModule:
    """The ε-greedy exploration module matching ``actor``: same action spec, key and ``action_mask`` key.

    Random actions are drawn only among the allowed ones of each row (``spec.update_mask``), so no masked
    action ever reaches the env or the replay buffer. Use ``TensorDictSequential(actor, egreedy)`` as the
    collector policy; it explores only under ``ExplorationType.RANDOM`` (the collector's default); call
    ``egreedy.step(frames)`` to anneal ε linearly from ``eps_init`` to ``eps_end`` over
    ``annealing_num_steps`` frames, or set ``egreedy.eps`` directly for another schedule.
    ``eps_init=1.0, eps_end=1.0`` gives a mask-aware uniform warm-up policy.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictSequential
        >>> actor = make_q_actor("lstm", feature_dim=2, num_actions=3)
        >>> explore = TensorDictSequential(actor, make_egreedy_module(actor, eps_init=1.0, eps_end=1.0))
        >>> td = TensorDict({"observation_window": torch.zeros(1000, 4, 2),
        ...                  "action_mask": torch.tensor([True, False, True]).expand(1000, 3)}, [1000])
        >>> sorted(explore(td)["action"].unique().tolist())
        [0, 2]
    """
    q_modules = [m for m in actor.modules() if isinstance(m, QValueModule)] if isinstance(actor, QValueActor) else []
    if len(q_modules) != 1:
        raise ConfigError(f"make_egreedy_module expects a QValueActor (see make_q_actor), got {type(actor).__name__}.")
    q_module = q_modules[0]
    for name, value in (("eps_init", eps_init), ("eps_end", eps_end)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
            raise ConfigError(f"{name} must be a probability in [0, 1], got {value!r}.")
    if eps_end > eps_init:
        raise ConfigError(f"eps_end={eps_end!r} must not exceed eps_init={eps_init!r} (ε only decreases).")
    positive_int("annealing_num_steps", annealing_num_steps, "make_egreedy_module")
    action_key = q_module.out_keys[0]
    # A copy: EGreedyModule writes the current mask into its spec, which must not leak into the actor's.
    spec = q_module.spec[action_key].clone()
    return EGreedyModule(
        spec,
        eps_init=float(eps_init),
        eps_end=float(eps_end),
        annealing_num_steps=annealing_num_steps,
        action_key=action_key,
        action_mask_key=q_module.action_mask_key,
    )
