"""LDGBA tables over letter classes: grown state by state, then trimmed, merged and expanded to letters."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ._graph import accepting_sccs, distinct_edges
from ._omega import Alphabet

__all__ = ["ClassTables", "grow", "merge_letter_classes", "only_sink", "reduce_tables", "SINK", "TooLarge"]

#: Key of the rejecting sink in :func:`grow`; transitions to it are the missing transitions of the source.
SINK: Hashable = ("sink",)

#: ``expand(key) -> (det, row, eps)``: whether the state is in the deterministic part, ``row[c] = (dst_key,
#: marks)`` for every letter class, and the keys of its ε-successors.
Expand = Callable[[Hashable], tuple[bool, Sequence[tuple[Hashable, int]], Sequence[Hashable]]]


class TooLarge(Exception):
    """:func:`grow` went past its state limit (a smaller automaton is already known)."""


@dataclass
class ClassTables:
    """An LDGBA over letter classes (``delta``/``marks`` are ``[Q, num_classes]``)."""

    alphabet: Alphabet
    delta: np.ndarray
    marks: np.ndarray
    eps: list[list[int]]
    det: np.ndarray
    initial: int
    num_sets: int
    _sink_memo: tuple | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def num_states(self) -> int:
        return int(self.delta.shape[0])

    def size(self) -> int:
        """Number of states without the rejecting sink (how Owl counts its automata)."""
        return self.num_states - int(self.sink() is not None)

    def sink(self) -> int | None:
        # Asked for many times per result; the tables are replaced, not changed in place, once built.
        # The memo holds the arrays it was computed from, and is used only while they are still the same objects.
        memo = self._sink_memo
        if memo is None or memo[0] is not self.delta or memo[1] is not self.marks or memo[2] != self.eps:
            loops = (self.delta == np.arange(self.num_states)[:, None]).all(1) & (self.marks == 0).all(1)
            loops &= np.array([not e for e in self.eps], bool)
            ids = np.flatnonzero(loops)
            sink = int(ids[0]) if ids.size else None
            memo = self._sink_memo = (self.delta, self.marks, [list(e) for e in self.eps], sink)
        return memo[3]


def grow(alphabet: Alphabet, num_sets: int, initial: Hashable, expand: Expand, limit: int | None = None) -> ClassTables:
    """Explore the states reachable from ``initial`` (breadth first) and tabulate them.

    Raises:
        TooLarge: more than ``limit`` states were reached.
    """
    ids: dict[Hashable, int] = {}
    keys: list[Hashable] = []
    queue: deque[int] = deque()

    def state(key: Hashable) -> int:
        if key not in ids:
            if limit is not None and len(keys) >= limit:
                raise TooLarge(limit)
            ids[key] = len(keys)
            keys.append(key)
            queue.append(ids[key])
        return ids[key]

    state(initial)
    delta: list[list[int]] = []
    marks: list[list[int]] = []
    eps: list[list[int]] = []
    det: list[bool] = []
    while queue:
        q = queue.popleft()
        if keys[q] == SINK:
            is_det, row, jumps = True, [(SINK, 0)] * alphabet.num_classes, []
        else:
            is_det, row, jumps = expand(keys[q])
        delta.append([state(dst) for dst, _ in row])
        marks.append([m for _, m in row])
        eps.append(sorted({state(dst) for dst in jumps}))
        det.append(is_det)
    return ClassTables(
        alphabet=alphabet,
        delta=np.array(delta, np.int64).reshape(len(keys), alphabet.num_classes),
        marks=np.array(marks, np.int64).reshape(len(keys), alphabet.num_classes),
        eps=eps,
        det=np.array(det, bool),
        initial=0,
        num_sets=num_sets,
    )


def only_sink(alphabet: Alphabet, num_sets: int) -> ClassTables:
    """The automaton of the empty language: one rejecting sink."""
    zeros = np.zeros((1, alphabet.num_classes), np.int64)
    return ClassTables(alphabet, zeros, zeros.copy(), [[]], np.ones(1, bool), 0, num_sets)


def _edges(t: ClassTables) -> list[tuple[int, int, int]]:
    triples = [tuple(e) for e in distinct_edges(t.delta, t.marks).tolist()]
    return triples + [(q, d, 0) for q, row in enumerate(t.eps) for d in row]


def _live(t: ClassTables) -> tuple[np.ndarray, np.ndarray]:
    """States that can still accept, and the component ids (for marks that can matter)."""
    edges = _edges(t)
    comp, good = accepting_sccs(edges, t.num_states, t.num_sets)
    live = np.array([c in good for c in comp], bool)
    pred: list[list[int]] = [[] for _ in range(t.num_states)]
    for a, b, _ in edges:
        pred[b].append(a)
    todo = list(np.flatnonzero(live))
    while todo:
        b = todo.pop()
        for a in pred[b]:
            if not live[a]:
                live[a] = True
                todo.append(a)
    return live, np.array([c if c in good else -1 for c in comp])


def _restrict(t: ClassTables, keep: np.ndarray, target: np.ndarray) -> ClassTables:
    """Keep the states ``keep`` (in this order); ``target[q]`` is the new id of old state ``q``."""
    return ClassTables(
        alphabet=t.alphabet,
        delta=target[t.delta[keep]],
        marks=t.marks[keep],
        eps=[sorted({int(target[d]) for d in t.eps[q]}) for q in keep],
        det=t.det[keep],
        initial=int(target[t.initial]),
        num_sets=t.num_sets,
    )


def _trim(t: ClassTables) -> ClassTables:
    """Collapse the states that cannot accept into one sink and drop marks outside accepting components."""
    live, comp = _live(t)
    n = t.num_states
    if not live[t.initial]:
        return only_sink(t.alphabet, t.num_sets)
    # Marks only count on edges inside an accepting component; elsewhere they are seen finitely often.
    inside = (comp[:, None] >= 0) & (comp[t.delta] == comp[:, None])
    marks = np.where(inside, t.marks, 0)
    eps = [[d for d in row if live[d]] for row in t.eps]
    keep = np.flatnonzero(live)
    need_sink = bool((~live[t.delta[keep]]).any())
    target = np.full(n, len(keep), np.int64)
    target[keep] = np.arange(len(keep))
    out = _restrict(ClassTables(t.alphabet, t.delta, marks, eps, t.det, t.initial, t.num_sets), keep, target)
    if need_sink:
        c = t.alphabet.num_classes
        out.delta = np.vstack([out.delta, np.full((1, c), len(keep), np.int64)])
        out.marks = np.vstack([out.marks, np.zeros((1, c), np.int64)])
        out.eps.append([])
        out.det = np.append(out.det, True)
    return out


def _merge_bisimilar(t: ClassTables) -> ClassTables:
    """Merge states that no run can tell apart: same part, same marks, same blocks after every letter and jump."""
    block = t.det.astype(np.int64)
    num_blocks = len(set(block.tolist()))
    while True:
        signature = {}
        new = np.empty(t.num_states, np.int64)
        for q in range(t.num_states):
            key = (
                int(block[q]),
                tuple(block[t.delta[q]].tolist()),
                tuple(t.marks[q].tolist()),
                tuple(sorted({int(block[d]) for d in t.eps[q]})),
            )
            new[q] = signature.setdefault(key, len(signature))
        block = new
        if len(signature) == num_blocks:
            break
        num_blocks = len(signature)
    if num_blocks == t.num_states:
        return t
    # Representatives: the first state of each block, numbered by first appearance.
    _, first = np.unique(block, return_index=True)
    order = np.argsort(first)
    rename = np.empty(num_blocks, np.int64)
    rename[order] = np.arange(num_blocks)
    return _restrict(t, first[order], rename[block])


def _renumber(t: ClassTables) -> ClassTables:
    """Breadth-first order from the initial state (which becomes 0), the sink last; unreachable states go."""
    sink = t.sink()
    order: list[int] = [t.initial]
    seen = {t.initial}
    i = 0
    while i < len(order):
        q = order[i]
        i += 1
        for d in list(t.eps[q]) + list(dict.fromkeys(t.delta[q].tolist())):
            if d not in seen:
                seen.add(d)
                order.append(d)
    if sink is not None and sink in seen and order[-1] != sink:
        order.remove(sink)
        order.append(sink)
    keep = np.array(order, np.int64)
    target = np.full(t.num_states, -1, np.int64)
    target[keep] = np.arange(len(keep))
    return _restrict(t, keep, target)


def _widen_deterministic_part(t: ClassTables) -> ClassTables:
    """States from which no ε-jump can be reached belong to the deterministic part (which stays closed)."""
    reaches = np.array([bool(e) for e in t.eps])
    pred: list[list[int]] = [[] for _ in range(t.num_states)]
    for q in range(t.num_states):
        for d in set(t.delta[q].tolist()):
            pred[d].append(q)
    todo = list(np.flatnonzero(reaches))
    while todo:
        d = todo.pop()
        for q in pred[d]:
            if not reaches[q]:
                reaches[q] = True
                todo.append(q)
    return ClassTables(t.alphabet, t.delta, t.marks, t.eps, t.det | ~reaches, t.initial, t.num_sets)


def merge_letter_classes(t: ClassTables) -> ClassTables:
    """Letter classes that every state reads alike (same successor, same marks) become one class."""
    columns = np.concatenate([t.delta, t.marks], 0).T
    _, first, inverse = np.unique(columns, axis=0, return_index=True, return_inverse=True)
    if first.size == columns.shape[0]:
        return t
    rank = np.empty(first.size, np.int64)
    rank[np.argsort(first)] = np.arange(first.size)
    keep = np.sort(first)
    old_to_new = rank[inverse.ravel()]
    alphabet = Alphabet(t.alphabet.aps, old_to_new[t.alphabet.letter_class], t.alphabet.representative[keep])
    return ClassTables(alphabet, t.delta[:, keep], t.marks[:, keep], t.eps, t.det, t.initial, t.num_sets)


def reduce_tables(t: ClassTables, mark_all: bool = False) -> ClassTables:
    """Trim, widen the deterministic part, merge bisimilar states, renumber.

    Args:
        t: the tables.
        mark_all: the source acceptance was ``t`` (every infinite run accepts): mark set 0 on every
            deterministic-part transition that avoids the sink, so that safety tasks still give reward.
    """
    t = _renumber(_merge_bisimilar(_widen_deterministic_part(_trim(t))))
    if mark_all:
        sink = t.sink()
        marks = np.where(t.det[:, None] & (t.delta != (-1 if sink is None else sink)), 1, 0)
        if sink is not None:
            marks[sink] = 0
        t = ClassTables(t.alphabet, t.delta, marks.astype(np.int64), t.eps, t.det, t.initial, t.num_sets)
        t = _renumber(_merge_bisimilar(t))
    return t
