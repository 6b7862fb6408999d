"""FIFO histories of automaton states and of received labels, appended only when the value changes."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Bounded, Composite, TensorSpec

from ..errors import ConfigError
from ._checks import ROOT_HINT, keep_unreset, parent_env, positive_int, require, spec_entry, vocab_size
from ._state import TensorDictStateTransform

__all__ = ["PAD_ID", "AutomatonHistory", "LabelHistory"]

#: Id of the slots of a history not yet filled (the Q-networks' ``pad_value``).
PAD_ID = -1


class _ChangeHistory(TensorDictStateTransform):
    """The last ``size`` distinct values of an integer key, newest last; see the subclasses."""

    #: a value never appended (the empty label), or None.
    ignored: int | None = None

    def __init__(self, size: int, in_key: NestedKey, out_key: NestedKey) -> None:
        self.size = positive_int("size", size, type(self).__name__)
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        self.vocab: int | None = None  # read from the env's spec of in_key

    # ------------------------------------------------------------------ specs
    def _vocab(self, source: Composite) -> tuple[int, TensorSpec]:
        """Number of distinct values and the spec of ``in_key``."""
        owner = type(self).__name__
        spec = spec_entry(source, self.in_key, owner, self._source_hint)
        return vocab_size(spec, self.in_key, owner), spec

    def _value(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The value the history records, read from a reset or ``next`` tensordict."""
        return require(tensordict, self.in_key, type(self).__name__, self._source_hint)

    def _add_spec(self, composite: Composite, source: Composite) -> Composite:
        vocab, spec = self._vocab(source)
        self.vocab = vocab
        shape = (*spec.shape, self.size)
        composite[self.out_key] = Bounded(low=PAD_ID, high=vocab - 1, shape=shape, dtype=torch.long, device=spec.device)
        return composite

    # ------------------------------------------------------------------ data
    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        owner = type(self).__name__
        value = self._value(tensordict_reset)
        if value.dtype.is_floating_point or value.dtype == torch.bool:
            raise ConfigError(f"{owner}: {self.in_key!r} must be an integer id, got dtype {value.dtype}.")
        history = torch.full((*value.shape, self.size), PAD_ID, dtype=torch.long, device=value.device)
        history.select(-1, -1).copy_(
            value if self.ignored is None else value.masked_fill(value == self.ignored, PAD_ID)
        )
        tensordict_reset.set(self.out_key, keep_unreset(tensordict, self.out_key, history))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        history = require(tensordict, self.out_key, type(self).__name__, ROOT_HINT)
        value = self._value(next_tensordict)
        append = value != history.select(-1, -1)
        if self.ignored is not None:
            append &= value != self.ignored
        shifted = torch.cat([history.narrow(-1, 1, self.size - 1), value.unsqueeze(-1)], -1)
        next_tensordict.set(self.out_key, torch.where(append.unsqueeze(-1), shifted, history))
        return next_tensordict

    def __repr__(self) -> str:
        return f"{type(self).__name__}(size={self.size}, in_key={self.in_key!r}, out_key={self.out_key!r})"


class AutomatonHistory(_ChangeHistory):
    """FIFO of the last ``size`` automaton states, appended only when q changes (the paper's q sequence).

    ``out_key`` long ``[*B, size]``, oldest first, newest last; slots not yet filled hold ``-1``
    (:data:`PAD_ID`); ``[*B]`` is the shape of ``in_key``, so per-agent ``("agents", "q")`` ``[N, 2]``
    gives one history per agent, ``("agents", "q_history")`` ``[N, 2, size]`` (each appends on its own
    agent's changes). At reset the history is ``[-1, ..., -1, q0]``; each step appends ``("next", q)``
    if it differs from the newest entry (an ε-jump of :class:`LDGBAProduct` changes q and is appended).
    The spec is ``Bounded(low=-1, high=Q - 1)``, so :func:`~torchrl_ltl.modules.make_q_actor` reads the
    vocabulary and the padding id from it. The history is registered as state (observation and state
    specs), like :class:`ObservationWindow`; calling the transform offline on a transition recomputes
    ``("next", out_key)``. Put it after the product in a ``Compose``.

    With ``visited_key`` the history records the state of the E-LDGBA instead: ``q * V + visited``, where
    ``visited`` (``Categorical(V)``) holds the acceptance sets already seen this round (the product's
    frontier reward). Spot keeps generalized acceptance, so ``GF(a & F b)`` is one state with a set for
    ``a`` and one for ``b``: its q never changes, and only the visited sets tell an agent which of ``a``
    and ``b`` is due. :func:`make_product_env` passes it whenever the product tracks visited sets. The
    vocabulary, read from the spec, is then ``Q * V``.

    Args:
        size: ``k``, the number of entries (at least 1).
        in_key: the automaton state, with a ``Categorical(Q)`` spec (written by :class:`LDGBAProduct`).
        out_key: the history.
        visited_key: the frontier's visited sets (``"visited"`` from :class:`LDGBAProduct`), or None.
        num_visited: ``V``, the number of values of ``visited_key`` (``2**num_sets``); read from the env's
            spec when attached, needed offline with ``visited_key``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> history = AutomatonHistory(3)
        >>> td = history(TensorDict({"q": torch.tensor([0])}, [1]))   # offline, a first step: [-1, -1, 0]
        >>> for q in [0, 2, 2, 1, 3]:
        ...     td["next"] = TensorDict({"q": torch.tensor([q])}, [1])
        ...     td = history(td)["next"]
        >>> td["q_history"].tolist()
        [[2, 1, 3]]
    """

    _source_hint = "the automaton state: put LDGBAProduct before AutomatonHistory"

    def __init__(
        self,
        size: int,
        in_key: NestedKey = "q",
        out_key: NestedKey = "q_history",
        *,
        visited_key: NestedKey | None = None,
        num_visited: int | None = None,
    ) -> None:
        super().__init__(size, in_key, out_key)
        if num_visited is not None:
            if visited_key is None:
                raise ConfigError(
                    f"AutomatonHistory: num_visited={num_visited!r} without visited_key; pass visited_key='visited' "
                    "or drop num_visited."
                )
            positive_int("num_visited", num_visited, "AutomatonHistory")
        self.visited_key = visited_key
        self._num_visited: int | None = num_visited  # else read from the spec of visited_key
        if visited_key is not None:
            self.in_keys = [in_key, visited_key]

    def _vocab(self, source: Composite) -> tuple[int, TensorSpec]:
        vocab, spec = super()._vocab(source)
        if self.visited_key is None:
            return vocab, spec
        visited = spec_entry(source, self.visited_key, type(self).__name__, self._frontier_hint)
        self._num_visited = vocab_size(visited, self.visited_key, type(self).__name__)
        return vocab * self._num_visited, spec

    def _value(self, tensordict: TensorDictBase) -> torch.Tensor:
        q = super()._value(tensordict)
        if self.visited_key is None:
            return q
        visited = require(tensordict, self.visited_key, type(self).__name__, self._frontier_hint)
        if self._num_visited is None:  # TorchRL may reset before it has asked for the specs
            parent = parent_env(self, "to read the number of visited sets; offline, pass num_visited=V")
            self._vocab(parent.full_observation_spec)
        return q * self._num_visited + visited

    _frontier_hint = "the visited acceptance sets: LDGBAProduct writes them with reward_mode='frontier'"

    def __repr__(self) -> str:
        extra = (
            "" if self.visited_key is None else f", visited_key={self.visited_key!r}, num_visited={self._num_visited}"
        )
        return super().__repr__()[:-1] + extra + ")"


class LabelHistory(_ChangeHistory):
    """FIFO of the last ``size`` received labels, appended only when a new non-empty label arrives.

    For an agent that does not know the task (the paper's label sequence ``l_t``). A label is appended
    when it is not empty (bitmask 0) and differs from the newest entry: staying in a labelled cell
    records it once, and so does a held ε-step. ``out_key`` long ``[*B, size]``, oldest first, ``-1``
    (:data:`PAD_ID`) in empty slots; at reset ``[-1, ..., -1, label0]`` (all ``-1`` if ``label0`` is
    empty). Labels are the env's own bitmasks (``env.aps`` bit order); the spec is
    ``Bounded(low=-1, high=2**|AP| - 1)``. State in the tensordict as for :class:`AutomatonHistory`.

    Args:
        size: ``k``, the number of entries (at least 1).
        in_key: the label bitmask, with a ``Categorical(2**|AP|)`` spec.
        out_key: the history.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> history = LabelHistory(3)
        >>> td = history(TensorDict({"label": torch.tensor([0])}, [1]))
        >>> for label in [1, 1, 0, 1, 2, 0, 0, 3]:
        ...     td["next"] = TensorDict({"label": torch.tensor([label])}, [1])
        ...     td = history(td)["next"]
        >>> td["label_history"].tolist()
        [[1, 2, 3]]
    """

    ignored = 0
    _source_hint = "the label bitmask"

    def __init__(self, size: int, in_key: NestedKey = "label", out_key: NestedKey = "label_history") -> None:
        super().__init__(size, in_key, out_key)
