"""The PL-POMDP model (paper Definition 1) as validated, immutable tensors."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

import torch

from ..automata.ldgba import MAX_PROPOSITIONS
from ..errors import ConfigError, ProbabilityError, ShapeError, TooManyPropositionsError, UnknownPropositionError
from ._sparse import IndexedNames, LazyNames, SparseTable

__all__ = ["MAX_DENSE_VIEW_BYTES", "PLPOMDP", "PROBABILITY_TOLERANCE"]

#: How far a probability row may sum from 1.
PROBABILITY_TOLERANCE = 1e-6
#: Largest dense table a sparse model materialises when asked for ``transitions``, ``observations`` or
#: ``rewards`` (1 GiB); a bigger one raises and points at the sparse accessors.
MAX_DENSE_VIEW_BYTES = 2**30

_FIELDS = (
    "transitions",
    "observations",
    "initial",
    "features",
    "aps",
    "rewards",
    "action_names",
    "observation_names",
    "state_names",
    "metadata",
)


def _as_float(name: str, value: Any) -> torch.Tensor:
    try:
        tensor = torch.as_tensor(value, dtype=torch.float64).detach().cpu().clone()
    except (TypeError, ValueError, RuntimeError) as err:
        raise ShapeError(f"{name} must be a numeric tensor or nested sequence, got {type(value).__name__}.") from err
    return tensor


def _where(index: Sequence[int], axes: Sequence[str]) -> str:
    return ", ".join(f"{axis}={i}" for axis, i in zip(axes, index, strict=False))


def _check_distribution(name: str, table: torch.Tensor, axes: Sequence[str]) -> None:
    """Raises :class:`ProbabilityError` at the first NaN, negative entry or row not summing to 1."""
    bad = torch.isnan(table) | torch.isinf(table)
    if bad.any():
        index = [int(i) for i in bad.nonzero()[0]]
        raise ProbabilityError(
            f"{name}[{_where(index, axes)}] is {table[tuple(index)].item()}; probabilities must be finite numbers."
        )
    negative = table < 0
    if negative.any():
        index = [int(i) for i in negative.nonzero()[0]]
        raise ProbabilityError(
            f"{name}[{_where(index, axes)}] = {table[tuple(index)].item():g} is negative; probabilities must be >= 0."
        )
    sums = table.sum(-1)
    off = (sums - 1).abs() > PROBABILITY_TOLERANCE
    if off.any():
        index = [int(i) for i in off.nonzero()[0]] if sums.dim() else []
        row = f"{name} row [{_where(index, axes[:-1])}]" if index else name
        raise ProbabilityError(
            f"{row} sums to {sums[tuple(index)].item():.7g}, not 1 (tolerance "
            f"{PROBABILITY_TOLERANCE:g}) over its last axis ({axes[-1]}); normalise it, "
            f"e.g. table / table.sum(-1, keepdim=True)."
        )


def _check_sparse_distribution(name: str, table: SparseTable, axes: Sequence[str]) -> None:
    """Raises :class:`ProbabilityError` at the first row of ``table`` not summing to 1 (entries are checked by it)."""
    sums = table.row_sums()
    off = (sums - 1).abs() > PROBABILITY_TOLERANCE
    if off.any():
        index = [int(i) for i in off.nonzero()[0]]
        raise ProbabilityError(
            f"{name} row [{_where(index, axes[:-1])}] sums to {sums[tuple(index)].item():.7g}, not 1 (tolerance "
            f"{PROBABILITY_TOLERANCE:g}) over its last axis ({axes[-1]}); normalise the row's probabilities."
        )


def _as_table(name: str, value: Any) -> torch.Tensor | SparseTable:
    return value if isinstance(value, SparseTable) else _as_float(name, value)


def _names(kind: str, names: Sequence[str] | None, count: int, default: str, lazy: bool = False):
    if names is None:
        return IndexedNames(default, count) if lazy else tuple(f"{default}{i}" for i in range(count))
    if isinstance(names, LazyNames):
        if len(names) != count:
            raise ShapeError(f"{kind} has {len(names)} names for {count} entries; give one name each.")
        return names
    names = tuple(str(n) for n in names)
    if len(names) != count:
        raise ShapeError(f"{kind} lists {len(names)} names {list(names)} for {count} entries; give one name each.")
    return names


def _check_aps(aps: Iterable[str]) -> tuple[str, ...]:
    if isinstance(aps, str):
        raise ConfigError(f"aps must be a sequence of proposition names, got the string {aps!r}; write ({aps!r},).")
    aps = tuple(aps)
    if any(not isinstance(p, str) or not p for p in aps):
        raise ConfigError(f"aps must be non-empty strings, got {list(aps)}.")
    duplicates = sorted({p for p in aps if aps.count(p) > 1})
    if duplicates:
        raise ConfigError(f"aps lists {duplicates} more than once; give each proposition once.")
    if len(aps) > MAX_PROPOSITIONS:
        raise TooManyPropositionsError(
            f"{len(aps)} atomic propositions {list(aps)}: at most {MAX_PROPOSITIONS} are supported, because a "
            f"label is a bitmask over them and automata tables have one column per bitmask."
        )
    return aps


def _label_bitmask(label: Any, aps: tuple[str, ...]) -> int:
    if isinstance(label, bool):
        raise UnknownPropositionError(f"label {label!r} is a bool; give an int bitmask or a tuple of names.")
    if isinstance(label, int):
        if not 0 <= label < 2 ** len(aps):
            raise UnknownPropositionError(
                f"label bitmask {label} sets bits beyond the {len(aps)} propositions {list(aps)} "
                f"(valid bitmasks are 0..{2 ** len(aps) - 1})."
            )
        return label
    if isinstance(label, str):
        raise UnknownPropositionError(
            f"label {label!r} is a string; give a tuple of proposition names such as ({label!r},), or () for none."
        )
    names = set(label)
    unknown = sorted(map(str, names - set(aps)))
    if unknown:
        raise UnknownPropositionError(f"propositions {unknown} are not among the model's aps {list(aps)}.")
    return sum(1 << i for i, p in enumerate(aps) if p in names)


def _ndim(value: Any) -> int:
    try:
        return torch.as_tensor(value).dim()
    except (TypeError, ValueError, RuntimeError):
        return -1


def _label_triples(labels: Any, num_states: int, aps: tuple[str, ...]) -> tuple[torch.Tensor, ...]:
    """``(state, bitmask, probability)`` triples from any of the accepted label formats."""
    if isinstance(labels, Mapping):
        unknown = [s for s in labels if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < num_states]
        if unknown:
            raise ShapeError(f"labels has keys {unknown[:5]} that are not state ids 0..{num_states - 1}.")
        states, values, probs = [], [], []
        for s in range(num_states):
            dist = labels.get(s, {(): 1.0})
            if not isinstance(dist, Mapping):
                raise ShapeError(
                    f"labels[{s}] must map label sets to probabilities, e.g. {{('a',): 0.9, (): 0.1}}, got {dist!r}."
                )
            for label, p in dist.items():
                states.append(s)
                values.append(_label_bitmask(label, aps))
                probs.append(float(p))
        return torch.tensor(states), torch.tensor(values), torch.tensor(probs, dtype=torch.float64)
    if isinstance(labels, (tuple, list)) and len(labels) == 2 and _ndim(labels[0]) == 2:
        values = torch.as_tensor(labels[0])
        probs = _as_float("label probabilities", labels[1])
        if values.is_floating_point() or values.is_complex() or values.dtype == torch.bool:
            raise ShapeError(f"label values must be integer bitmasks, got dtype {values.dtype}.")
        if values.dim() != 2 or values.shape[0] != num_states or probs.shape != values.shape:
            raise ShapeError(
                f"labels as (values, probs) must both have shape [S={num_states}, K], got "
                f"{list(values.shape)} and {list(probs.shape)}."
            )
        states = torch.arange(num_states).unsqueeze(-1).expand_as(values)
        return states.reshape(-1), values.reshape(-1).long(), probs.reshape(-1)
    dense = _as_float("labels", labels)
    if dense.shape != (num_states, 2 ** len(aps)):
        raise ShapeError(
            f"labels as a dense table must have shape [S={num_states}, 2**|aps|={2 ** len(aps)}], got "
            f"{list(dense.shape)}; or pass (values, probs) or a dict {{state: {{label: probability}}}}."
        )
    states, values = torch.meshgrid(torch.arange(num_states), torch.arange(2 ** len(aps)), indexing="ij")
    return states.reshape(-1), values.reshape(-1), dense.reshape(-1)


def _label_table(labels: Any, num_states: int, aps: tuple[str, ...]) -> tuple[torch.Tensor, torch.Tensor]:
    """Canonical ``(values long [S, K], probs float64 [S, K])``: one entry per distinct label, sorted."""
    states, values, probs = _label_triples(labels, num_states, aps)
    for name, bad in (("NaN or infinite", ~torch.isfinite(probs)), ("negative", probs < 0)):
        if bad.any():
            i = int(bad.nonzero()[0])
            raise ProbabilityError(
                f"labels: state {int(states[i])} gives label {int(values[i])} ({_label_names(int(values[i]), aps)}) "
                f"the {name} probability {probs[i].item():g}; probabilities must be finite and >= 0."
            )
    out_of_range = (values < 0) | (values >= 2 ** len(aps))
    if out_of_range.any():
        i = int(out_of_range.nonzero()[0])
        raise UnknownPropositionError(
            f"labels: state {int(states[i])} has label bitmask {int(values[i])}, outside 0..{2 ** len(aps) - 1} "
            f"for the {len(aps)} propositions {list(aps)}."
        )
    sums = torch.zeros(num_states, dtype=torch.float64).index_add_(0, states, probs)
    off = (sums - 1).abs() > PROBABILITY_TOLERANCE
    if off.any():
        s = int(off.nonzero()[0])
        raise ProbabilityError(
            f"labels row [s={s}] sums to {sums[s].item():.7g}, not 1 (tolerance {PROBABILITY_TOLERANCE:g}); the "
            f"label probabilities of each state must sum to 1 (states missing from a dict get the empty label)."
        )
    keep = probs > 0
    keys, inverse = torch.unique(states[keep] * 2 ** len(aps) + values[keep], return_inverse=True)
    merged = torch.zeros(len(keys), dtype=torch.float64).index_add_(0, inverse, probs[keep])
    row, value = keys // 2 ** len(aps), keys % 2 ** len(aps)
    counts = torch.bincount(row, minlength=num_states)
    slot = torch.arange(len(keys)) - (counts.cumsum(0) - counts)[row]
    width = int(counts.max())
    out_values = torch.zeros(num_states, width, dtype=torch.long)
    out_probs = torch.zeros(num_states, width, dtype=torch.float64)
    out_values[row, slot] = value
    out_probs[row, slot] = merged
    return out_values, out_probs


def _label_names(bitmask: int, aps: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(p for i, p in enumerate(aps) if bitmask >> i & 1)


class PLPOMDP:
    """A probabilistic-labeled POMDP: transitions, observations, probabilistic labels, as tensors.

    Paper Definition 1: from state ``s`` action ``a`` leads to ``s'`` with probability ``T(s, a, s')``;
    there the agent perceives observation ``o`` with probability ``Ω(s', o)`` (or ``Ω(s', a, o)``) and the
    world emits a label — a set of atomic propositions, written as a bitmask (bit ``i`` = ``aps[i]``) —
    with probability ``P_L(s', l)``. A state with a single label of probability 1 is a static event,
    otherwise a dynamic one. The network sees ``features[o]``, never ``s``.

    Every table is validated on construction: wrong shapes raise :class:`~torchrl_ltl.errors.ShapeError`;
    negative entries or rows not summing to 1 (within :data:`PROBABILITY_TOLERANCE`) raise
    :class:`~torchrl_ltl.errors.ProbabilityError` naming the table, the row and its sum. The model is
    immutable: attributes cannot be reassigned, inputs are copied, and the tensors it hands out must
    not be modified in place. Probability and reward tables are kept in float64 so exact computations
    (value iteration) lose nothing; features are float32 (network input).

    A large world keeps ``T`` and ``Ω`` as :class:`~torchrl_ltl.envs.SparseTable` s (a few successors per
    row, see :attr:`is_sparse`); then ``features`` must be given, rewards are per arrival ``[S]``,
    :meth:`sparse_transitions` / :meth:`sparse_observations` read the tables and the dense accessors
    (:attr:`transitions`, :attr:`observations`) materialise only tables up to :data:`MAX_DENSE_VIEW_BYTES`.

    Args:
        transitions: ``T``, ``[S, A, S]``: a dense tensor or a :class:`~torchrl_ltl.envs.SparseTable`.
        observations: ``Ω``, ``[S, O]`` or action-dependent ``[S, A, O]``, dense or sparse as ``transitions``.
        labels: ``P_L`` in one of three forms: a dict ``{state: {label: probability}}`` whose labels are
            tuples of proposition names or int bitmasks (states left out emit the empty label ``()``);
            a pair ``(values [S, K] long bitmasks, probs [S, K])`` (as returned by :meth:`label_distribution`);
            or a dense ``[S, 2**len(aps)]`` table (as returned by :meth:`label_table`).
        initial: initial-state distribution ``[S]``.
        features: ``[O, F]`` feature vector of each observation; default the one-hot identity ``[O, O]``.
        aps: names of the atomic propositions, in label-bit order (at most 16).
        rewards: optional ``R(s, a, s')``, any shape broadcastable to ``[S, A, S]`` (``[S]`` is a reward
            for arriving in ``s'``, the only shape a sparse model takes); ``None`` means no reward of the
            world's own.
        action_names, observation_names, state_names: display names; default ``a0..``, ``o0..``, ``s0..``.
        metadata: free read-only information (a map builder, the paper's settings...).

    Examples:
        A two-state world: ``go`` moves to state 1 w.p. 0.8, where ``a`` holds 90% of the time.

        >>> import torch
        >>> from torchrl_ltl.envs import PLPOMDP
        >>> T = torch.tensor([[[1.0, 0.0], [0.2, 0.8]], [[0.0, 1.0], [0.0, 1.0]]])
        >>> model = PLPOMDP(T, torch.eye(2), {1: {("a",): 0.9, (): 0.1}}, [1.0, 0.0],
        ...                 aps=("a",), action_names=("stay", "go"))
        >>> model.num_states, model.num_actions, model.num_observations, model.num_features
        (2, 2, 2, 2)
        >>> values, probs = model.label_distribution()
        >>> values.tolist(), probs.tolist()
        ([[0, 0], [0, 1]], [[1.0, 0.0], [0.1, 0.9]])
        >>> PLPOMDP(T, torch.eye(2), {}, [0.5, 0.4], aps=("a",))  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_ltl.errors.ProbabilityError: initial sums to 0.9, not 1 (tolerance 1e-06) ...

        The same world with sparse tables:

        >>> from torchrl_ltl.envs import SparseTable
        >>> sparse = PLPOMDP(SparseTable.from_dense(T), SparseTable.from_dense(torch.eye(2)),
        ...                  {1: {("a",): 0.9, (): 0.1}}, [1.0, 0.0], torch.eye(2), aps=("a",))
        >>> sparse.is_sparse, sparse.sparse_transitions().width, torch.equal(sparse.transitions, T)
        (True, 2, True)
    """

    __slots__ = tuple(f"_{f}" for f in _FIELDS) + ("_label_values", "_label_probs")

    def __init__(
        self,
        transitions: Any,
        observations: Any,
        labels: Any,
        initial: Any,
        features: Any = None,
        *,
        aps: Sequence[str],
        rewards: Any = None,
        action_names: Sequence[str] | None = None,
        observation_names: Sequence[str] | None = None,
        state_names: Sequence[str] | None = None,
        metadata: Mapping[str, Any] | None = None,
    ) -> None:
        transitions = _as_table("transitions", transitions)
        sparse = isinstance(transitions, SparseTable)
        if transitions.dim() != 3 or transitions.shape[0] < 1 or transitions.shape[1] < 1:
            raise ShapeError(f"transitions must have shape [S, A, S] with S, A >= 1, got {list(transitions.shape)}.")
        num_states, num_actions = transitions.shape[:2]
        if transitions.shape[2] != num_states:
            raise ShapeError(
                f"transitions must have shape [S, A, S]; got {list(transitions.shape)}, whose last axis "
                f"({transitions.shape[2]}) differs from its first ({num_states})."
            )
        check = _check_sparse_distribution if sparse else _check_distribution
        check("transitions", transitions, ("s", "a", "s'"))

        observations = _as_table("observations", observations)
        if isinstance(observations, SparseTable) != sparse:
            raise ConfigError(
                "transitions and observations must both be dense tensors or both SparseTables, got "
                f"{type(transitions).__name__} and {type(observations).__name__}; convert one with "
                "SparseTable.from_dense(...) or .to_dense()."
            )
        if observations.dim() == 2 and observations.shape[0] == num_states:
            axes = ("s'", "o")
        elif observations.dim() == 3 and observations.shape[:2] == (num_states, num_actions):
            axes = ("s'", "a", "o")
        else:
            raise ShapeError(
                f"observations must have shape [S={num_states}, O] or [S={num_states}, A={num_actions}, O], "
                f"got {list(observations.shape)}."
            )
        if observations.shape[-1] < 1:
            raise ShapeError("observations must have at least one observation (O >= 1), got O = 0.")
        check("observations", observations, axes)
        num_observations = observations.shape[-1]

        initial = _as_float("initial", initial)
        if initial.shape != (num_states,):
            raise ShapeError(f"initial must have shape [S={num_states}], got {list(initial.shape)}.")
        _check_distribution("initial", initial, ("s",))

        if features is None:
            if sparse:
                raise ConfigError(
                    f"a sparse model needs features: the default one-hot identity would be [O, O] = "
                    f"[{num_observations:,}, {num_observations:,}]; pass features [O, F], e.g. cell coordinates."
                )
            features = torch.eye(num_observations)
        features = _as_float("features", features)
        if features.dim() != 2 or features.shape[0] != num_observations or features.shape[1] < 1:
            raise ShapeError(
                f"features must have shape [O={num_observations}, F] with F >= 1, got {list(features.shape)}."
            )
        if not torch.isfinite(features).all():
            index = [int(i) for i in (~torch.isfinite(features)).nonzero()[0]]
            raise ConfigError(f"features[o={index[0]}, f={index[1]}] is not finite; features must be finite.")

        if rewards is not None:
            rewards = _as_float("rewards", rewards)
            if sparse and rewards.shape != (num_states,):
                raise ShapeError(
                    f"a sparse model takes rewards as [S={num_states}] (a reward for arriving in s'), got "
                    f"{list(rewards.shape)}; give dense transitions for a reward R(s, a, s') of another shape."
                )
            if not sparse:
                try:
                    rewards = torch.broadcast_to(rewards, transitions.shape).clone()
                except RuntimeError as err:
                    raise ShapeError(
                        f"rewards of shape {list(rewards.shape)} do not broadcast to [S, A, S] = "
                        f"{list(transitions.shape)}; use [S, A, S], [A, S] or [S] (a reward for arriving in s')."
                    ) from err
            if not torch.isfinite(rewards).all():
                index = [int(i) for i in (~torch.isfinite(rewards)).nonzero()[0]]
                where = _where(index, ("s", "a", "s'") if not sparse else ("s'",))
                raise ConfigError(f"rewards[{where}] is not finite; rewards must be finite.")

        aps = _check_aps(aps)
        label_values, label_probs = _label_table(labels, num_states, aps)
        set_ = object.__setattr__
        set_(self, "_label_values", label_values)
        set_(self, "_label_probs", label_probs)
        set_(self, "_transitions", transitions)
        set_(self, "_observations", observations)
        set_(self, "_initial", initial)
        set_(self, "_features", features.to(torch.float32))
        set_(self, "_aps", aps)
        set_(self, "_rewards", rewards)
        set_(self, "_action_names", _names("action_names", action_names, num_actions, "a"))
        set_(
            self,
            "_observation_names",
            _names("observation_names", observation_names, num_observations, "o", lazy=sparse),
        )
        set_(self, "_state_names", _names("state_names", state_names, num_states, "s", lazy=sparse))
        set_(self, "_metadata", MappingProxyType(dict(metadata or {})))

    def __getstate__(self) -> dict[str, Any]:
        # mappingproxy does not pickle; the state protocol (not __reduce__ args) keeps metadata cycles working.
        state = {name: getattr(self, name) for name in self.__slots__}
        state["_metadata"] = dict(self._metadata)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name, value in state.items():
            object.__setattr__(self, name, MappingProxyType(value) if name == "_metadata" else value)

    def __setattr__(self, name: str, value: Any) -> None:
        if hasattr(self, "_metadata"):
            raise AttributeError(f"PLPOMDP is immutable; use model.replace({name.lstrip('_')}=...) for a copy.")
        object.__setattr__(self, name, value)

    # --- tables -------------------------------------------------------------------------------------
    @property
    def is_sparse(self) -> bool:
        """True when the tables are :class:`~torchrl_ltl.envs.SparseTable` s (large worlds)."""
        return isinstance(self._transitions, SparseTable)

    def _dense(self, name: str, table: SparseTable | torch.Tensor, accessor: str) -> torch.Tensor:
        if not isinstance(table, SparseTable):
            return table
        if table.dense_nbytes() > MAX_DENSE_VIEW_BYTES:
            raise ConfigError(
                f"this model stores {name} sparsely: as a dense {list(table.shape)} float64 tensor it would need "
                f"{table.dense_nbytes() / 2**30:,.1f} GiB (above MAX_DENSE_VIEW_BYTES = "
                f"{MAX_DENSE_VIEW_BYTES / 2**30:g} GiB); read it with model.{accessor}() instead."
            )
        return table.to_dense()

    @property
    def transitions(self) -> torch.Tensor:
        """``T(s, a, s')``, float64 ``[S, A, S]``.

        Of a sparse model, a dense copy made on each access (up to :data:`MAX_DENSE_VIEW_BYTES`, else
        :class:`~torchrl_ltl.errors.ConfigError`); :meth:`sparse_transitions` works for every model.
        """
        return self._dense("transitions", self._transitions, "sparse_transitions")

    @property
    def observations(self) -> torch.Tensor:
        """``Ω(s', o)`` float64 ``[S, O]``, or ``Ω(s', a, o)`` ``[S, A, O]`` (dense; see :attr:`transitions`)."""
        return self._dense("observations", self._observations, "sparse_observations")

    def sparse_transitions(self) -> SparseTable:
        """``T`` as a :class:`~torchrl_ltl.envs.SparseTable` ``[S, A, S]`` (of a dense model, made on each call)."""
        return self._sparse(self._transitions)

    def sparse_observations(self) -> SparseTable:
        """``Ω`` as a :class:`~torchrl_ltl.envs.SparseTable` ``[S, O]`` or ``[S, A, O]``."""
        return self._sparse(self._observations)

    def sparse_reset_observations(self) -> SparseTable:
        """:meth:`reset_observations` as a :class:`~torchrl_ltl.envs.SparseTable` ``[S, O]``."""
        table = self.sparse_observations()
        if not self.observation_depends_on_action:
            return table
        # The average over actions: every action's entries side by side, each weighted 1 / A.
        index = table.index.reshape(self.num_states, -1)
        probs = table.probs.reshape(self.num_states, -1) / self.num_actions
        return SparseTable(index, probs, self.num_observations)

    @staticmethod
    def _sparse(table: SparseTable | torch.Tensor) -> SparseTable:
        return table if isinstance(table, SparseTable) else SparseTable.from_dense(table)

    @property
    def initial(self) -> torch.Tensor:
        """Initial-state distribution, float64 ``[S]``."""
        return self._initial

    @property
    def features(self) -> torch.Tensor:
        """Feature vector of each observation, float32 ``[O, F]``."""
        return self._features

    @property
    def rewards(self) -> torch.Tensor | None:
        """``R(s, a, s')`` float64 ``[S, A, S]``, or ``None`` when the world has no reward of its own.

        Of a sparse model, the expanded view of :attr:`arrival_rewards` (it allocates nothing; do not
        reshape it, that copies ``S * A * S`` numbers).
        """
        if self._rewards is None or not self.is_sparse:
            return self._rewards
        return self._rewards.expand(self.num_states, self.num_actions, self.num_states)

    @property
    def arrival_rewards(self) -> torch.Tensor | None:
        """A sparse model's reward ``R(s')`` for arriving in ``s'``, float64 ``[S]``; ``None`` otherwise."""
        return self._rewards if self.is_sparse else None

    def expected_rewards(self) -> torch.Tensor:
        """``E[R(s, a, s')]`` over ``s' ~ T(s, a, ·)``, float64 ``[S, A]`` (zeros when there is no reward)."""
        if self._rewards is None:
            return torch.zeros(self.num_states, self.num_actions, dtype=torch.float64)
        if self.is_sparse:
            table = self._transitions
            return (table.probs * self._rewards[table.index]).sum(-1)
        return (self._transitions * self._rewards).sum(-1)

    def label_distribution(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(values long [S, K], probs float64 [S, K])``: state ``s`` emits ``values[s, k]`` w.p. ``probs[s, k]``.

        ``K`` is the largest number of distinct labels of any state; shorter rows are padded with
        value 0 and probability 0. Labels within a row are distinct and sorted.
        """
        return self._label_values, self._label_probs

    def reset_observations(self) -> torch.Tensor:
        """``Ω(s0, ·)`` float64 ``[S, O]``, what is perceived at reset, before any action.

        The observation table itself when it does not depend on the action; otherwise its average over
        actions (no action has been taken, so none is preferred).
        """
        if self.is_sparse:
            return self._dense("reset observations", self.sparse_reset_observations(), "sparse_reset_observations")
        return self._observations.mean(1) if self.observation_depends_on_action else self._observations

    def label_table(self) -> torch.Tensor:
        """The dense label distribution ``P_L``, float64 ``[S, 2**len(aps)]``."""
        dense = torch.zeros(self.num_states, 2 ** len(self._aps), dtype=torch.float64)
        return dense.scatter_add_(1, self._label_values, self._label_probs)

    # --- sizes and names -----------------------------------------------------------------------------
    @property
    def num_states(self) -> int:
        """``S``."""
        return self._transitions.shape[0]

    @property
    def num_actions(self) -> int:
        """``A``."""
        return self._transitions.shape[1]

    @property
    def num_observations(self) -> int:
        """``O``."""
        return self._observations.shape[-1]

    @property
    def num_features(self) -> int:
        """``F``, the length of an observation's feature vector."""
        return self._features.shape[1]

    @property
    def observation_depends_on_action(self) -> bool:
        """True when ``observations`` is ``Ω(s', a, o)``."""
        return self._observations.dim() == 3

    @property
    def aps(self) -> tuple[str, ...]:
        """Atomic proposition names; label bit ``i`` is ``aps[i]``."""
        return self._aps

    @property
    def action_names(self) -> tuple[str, ...]:
        return self._action_names

    @property
    def observation_names(self) -> tuple[str, ...]:
        return self._observation_names

    @property
    def state_names(self) -> tuple[str, ...]:
        return self._state_names

    @property
    def metadata(self) -> Mapping[str, Any]:
        """Read-only free information attached by whoever built the model."""
        return self._metadata

    # --- helpers -------------------------------------------------------------------------------------
    def label_bitmask(self, label: int | Iterable[str]) -> int:
        """A label given as proposition names (or an int bitmask), as a bitmask over :attr:`aps`."""
        return _label_bitmask(label, self._aps)

    def label_names(self, bitmask: int) -> tuple[str, ...]:
        """The propositions set in ``bitmask``, in :attr:`aps` order."""
        _label_bitmask(int(bitmask), self._aps)
        return _label_names(int(bitmask), self._aps)

    def replace(self, **changes: Any) -> PLPOMDP:
        """A validated copy with some constructor arguments changed, e.g. ``model.replace(initial=...)``."""
        unknown = sorted(set(changes) - {*_FIELDS, "labels"})
        if unknown:
            raise ConfigError(f"PLPOMDP.replace got unknown fields {unknown}; valid fields are {[*_FIELDS, 'labels']}.")
        kwargs = {f: getattr(self, f"_{f}") for f in _FIELDS}
        kwargs["labels"] = (self._label_values, self._label_probs)
        kwargs.update(changes)
        return PLPOMDP(
            kwargs.pop("transitions"),
            kwargs.pop("observations"),
            kwargs.pop("labels"),
            kwargs.pop("initial"),
            kwargs.pop("features"),
            **kwargs,
        )

    def __repr__(self) -> str:
        dependency = "S, A, O" if self.observation_depends_on_action else "S, O"
        return (
            f"PLPOMDP(S={self.num_states}, A={self.num_actions}, O={self.num_observations} [{dependency}], "
            f"F={self.num_features}, aps={self._aps}, rewards={'yes' if self._rewards is not None else 'none'})"
        )
