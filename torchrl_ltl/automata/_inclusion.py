"""Language inclusion between the states of a deterministic generalized Büchi automaton.

Direct simulation (:func:`._gfm.direct_simulation_tables`) shows ``L(d) ⊆ L(e)`` only when ``e`` sees every
mark of ``d`` on the same step; ``GF(b & X c)`` started before and after a ``b`` accepts the same words
with the marks one step apart. For deterministic states inclusion is decided exactly by the product of the
two runs: ``L(d) ⊄ L(e)`` iff from ``(d, e)`` a cycle is reachable on which ``d`` sees every set and ``e``
misses one set ``j``. Like simulation it carries over to successors (what ``d`` accepts after a letter,
``e`` accepts after it too), which is what the ε-jump reductions and the good-for-MDPs certificate need.
"""

from __future__ import annotations

import numpy as np

from ._gfm import direct_simulation_tables
from ._tables import ClassTables

__all__ = ["INCLUSION_MAX_EDGES", "det_part_inclusion", "language_inclusion_tables"]

#: The product of ``n`` deterministic states over ``C`` letter classes has ``n² C`` edges: beyond this many only
#: direct simulation is used.
INCLUSION_MAX_EDGES = 400_000


def _can_reach(succ: np.ndarray, allowed: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Nodes with a path (over allowed edges) to a node of ``target``, ``target`` included."""
    reach = target.copy()
    while True:
        nxt = reach | (allowed & reach[succ]).any(1)
        if (nxt == reach).all():
            return reach
        reach = nxt


def _accepting_cycle_nodes(succ: np.ndarray, allowed: np.ndarray, marks: np.ndarray, num_sets: int) -> np.ndarray:
    """Nodes on an allowed cycle that sees every one of ``num_sets`` sets, or from which such a cycle is reached.

    Emerson–Lei's fixpoint: keep the nodes that can reach, inside the kept nodes, an edge of every set
    leading back into them; what survives holds such cycles, and the answer is what can reach it (over any edge).
    """
    keep = np.ones(succ.shape[0], bool)
    while True:
        inside = allowed & keep[succ] & keep[:, None]
        new = keep & inside.any(1)
        for s in range(num_sets):
            hits = (inside & (marks >> s & 1).astype(bool)).any(1) & new
            new &= _can_reach(succ, inside, hits)
        if (new == keep).all():
            break
        keep = new
    return _can_reach(succ, np.ones_like(allowed), keep)


def language_inclusion_tables(delta: np.ndarray, marks: np.ndarray, num_sets: int) -> np.ndarray:
    """``incl[d, e]``: ``L(d) ⊆ L(e)`` for the states of a closed deterministic automaton (``delta [n, C]``).

    Acceptance: every one of ``num_sets`` sets is seen infinitely often (marks are bitmasks).

    Examples:
        >>> import numpy as np
        >>> # GF b over classes (b, !b): state 0 marks b-edges, state 1 marks the edge after a b-edge.
        >>> delta = np.array([[0, 0], [2, 1], [2, 1]])
        >>> marks = np.array([[1, 0], [0, 0], [1, 1]])
        >>> language_inclusion_tables(delta, marks, 1).astype(int)
        array([[1, 1, 1],
               [1, 1, 1],
               [1, 1, 1]])
    """
    n, num_classes = delta.shape
    # Product node d * n + e on class c moves to delta[d, c] * n + delta[e, c].
    succ = (delta[:, None, :] * n + delta[None, :, :]).reshape(n * n, num_classes)
    left = np.broadcast_to(marks[:, None, :], (n, n, num_classes)).reshape(n * n, num_classes)
    right = np.broadcast_to(marks[None, :, :], (n, n, num_classes)).reshape(n * n, num_classes)
    bad = np.zeros(n * n, bool)
    for j in range(num_sets):
        allowed = (right >> j & 1) == 0
        bad |= _accepting_cycle_nodes(succ, allowed, left, num_sets)
    return ~bad.reshape(n, n)


def det_part_inclusion(t: ClassTables) -> np.ndarray:
    """``incl[d, e]``: ``L(d) ⊆ L(e)`` for deterministic-part states of ``t`` (False outside that part).

    Decided exactly when the product has at most :data:`INCLUSION_MAX_EDGES` edges; beyond, shown by direct
    simulation.
    """
    key = (t.delta.tobytes(), t.marks.tobytes(), t.det.tobytes(), t.delta.shape, t.num_sets)
    if key not in _MEMO:
        if len(_MEMO) >= _MEMO_SIZE:
            _MEMO.pop(next(iter(_MEMO)))
        _MEMO[key] = _det_part_inclusion(t)
        _MEMO[key].flags.writeable = False
    return _MEMO[key]


#: The jump reductions and the certificate ask again about the same tables: the last answers are kept.
_MEMO: dict[tuple, np.ndarray] = {}
_MEMO_SIZE = 64


def _det_part_inclusion(t: ClassTables) -> np.ndarray:
    n = t.num_states
    sink = t.sink()
    part = np.flatnonzero(t.det)
    index = np.full(n, -1, np.int64)
    index[part] = np.arange(part.size)
    incl = np.zeros((n, n), bool)
    if part.size**2 * t.alphabet.num_classes <= INCLUSION_MAX_EDGES:
        incl[np.ix_(part, part)] = language_inclusion_tables(index[t.delta[part]], t.marks[part], t.num_sets)
    else:
        incl[np.ix_(part, part)] = direct_simulation_tables(
            index[t.delta[part]], t.marks[part], np.ones(part.size, bool), None if sink is None else int(index[sink])
        )
    return incl
