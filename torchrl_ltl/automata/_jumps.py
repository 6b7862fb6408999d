"""Reductions of the ε-jumps of LDGBA tables that keep both the language and goodness for MDPs.

All rest on language inclusion between deterministic-part states (:func:`._inclusion.det_part_inclusion`):

* a jump ``q -> d`` is dropped when ``q`` has another jump ``q -> e`` with ``L(d) ⊆ L(e)``: a strategy
  that would take the first takes the second and moves on as before, winning at least as often;
* a jump ``q -> d`` is added when ``L(d) ⊆ L(q)``: the language stays, a strategy may ignore the new jump,
  and no strategy wins more often than the formula holds. States that then differ in nothing merge;
* an initial-part state ``q`` with a jump ``q -> t`` and ``L(q) ⊆ L(t)`` (so ``L(q) = L(t)``) is replaced by
  ``t``: from ``t``, which is deterministic, a run accepts exactly the words of ``L(q)``, as the best
  strategy from ``q`` does;
* a jump ``q -> d`` from a state that reads every letter back to itself, into a state ``d`` that reads every
  letter to one state ``u`` without marks, becomes ``q -> u``: a run that jumped to ``d`` before a letter now
  reads the letter in ``q`` and jumps to ``u`` after it, the same run one state shorter; a strategy decides
  the same jump one step later, with more information, so it wins at least as often.
"""

from __future__ import annotations

import numpy as np

from ._inclusion import det_part_inclusion
from ._tables import ClassTables

__all__ = ["drop_dominated_jumps", "add_covered_jumps", "absorb_into_jump_targets", "postpone_jumps"]


def _simulation(t: ClassTables) -> np.ndarray:
    return det_part_inclusion(t)


def _with_eps(t: ClassTables, eps: list[list[int]]) -> ClassTables:
    return ClassTables(t.alphabet, t.delta, t.marks, eps, t.det, t.initial, t.num_sets)


def drop_dominated_jumps(t: ClassTables) -> ClassTables:
    """Keep only the jumps of each state whose targets no other of its targets simulates (ties: the lowest id)."""
    if not any(t.eps):
        return t
    sim = _simulation(t)
    eps = []
    for row in t.eps:
        kept = []
        for d in row:
            beaten = any(e != d and sim[d, e] and (not sim[e, d] or e < d) for e in row)
            if not beaten:
                kept.append(d)
        eps.append(kept)
    return _with_eps(t, eps)


def add_covered_jumps(t: ClassTables) -> ClassTables:
    """Give each initial-part state a jump to every jump target whose language its own language includes.

    ``L(d) ⊆ L(q)`` is the least relation that holds when the sink is ``d``, when ``q`` is in the
    deterministic part and simulates ``d``, when a jump target of ``q`` simulates ``d``, or when it holds
    for the successors of ``q`` and ``d`` on every letter class (a deterministic ``d`` reads each letter one
    way, and what ``q`` accepts after a letter it accepts with that letter in front).
    """
    targets = sorted({d for row in t.eps for d in row})
    if not targets:
        return t
    sim = _simulation(t)
    n = t.num_states
    covers = np.zeros((n, n), bool)  # covers[q, d]: L(d) ⊆ L(q) shown so far
    covers[t.det] = sim[:, t.det].T
    for q in np.flatnonzero(~t.det):
        if t.eps[q]:
            covers[q] = sim[:, t.eps[q]].any(1)
    sink = t.sink()
    if sink is not None:
        covers[:, sink] = True
    covers[:, ~t.det] = False
    initial = np.flatnonzero(~t.det)
    det = np.flatnonzero(t.det)
    while True:
        step = covers[t.delta[initial][:, None, :], t.delta[det][None, :, :]].all(2)
        grown = covers[np.ix_(initial, det)] | step
        if (grown == covers[np.ix_(initial, det)]).all():
            break
        covers[np.ix_(initial, det)] = grown
    eps = [list(row) for row in t.eps]
    for q in initial.tolist():
        eps[q] = sorted(set(eps[q]) | {d for d in targets if covers[q, d]})
    return _with_eps(t, eps)


def absorb_into_jump_targets(t: ClassTables) -> ClassTables:
    """Replace every initial-part state by a jump target of its own that accepts all it accepts.

    ``L(q) ⊆ L(e)`` for deterministic ``e`` is the greatest relation such that every jump target of ``q`` is
    simulated by ``e`` and the relation holds again for the successors of ``q`` and ``e`` on every letter
    class (for ``q`` in the deterministic part: ``e`` simulates ``q``). A run of ``q`` accepts only after a
    jump, so it is shadowed by ``e`` until then and dominated after it.
    """
    initial = np.flatnonzero(~t.det)
    if not any(t.eps[q] for q in initial):
        return t
    sim = _simulation(t)
    n = t.num_states
    below = sim.copy()  # below[x, e]: L(x) ⊆ L(e) shown (rows: any state; columns: deterministic states)
    sink = t.sink()
    if sink is not None:
        below[sink, t.det] = True
    det = np.flatnonzero(t.det)
    for q in initial:
        row = np.ones(n, bool)
        for e in t.eps[q]:
            row &= sim[e]
        below[q] = row & t.det
    while True:
        step = below[t.delta[initial][:, None, :], t.delta[det][None, :, :]].all(2)
        kept = below[np.ix_(initial, det)] & step
        if (kept == below[np.ix_(initial, det)]).all():
            break
        below[np.ix_(initial, det)] = kept
    target = np.arange(n)
    for q in initial.tolist():
        fits = [e for e in t.eps[q] if below[q, e]]
        if fits:
            target[q] = fits[0]
    if (target == np.arange(n)).all():
        return t
    eps = [list(row) for row in t.eps]
    return ClassTables(t.alphabet, target[t.delta], t.marks, eps, t.det, int(target[t.initial]), t.num_sets)


def postpone_jumps(t: ClassTables) -> ClassTables:
    """Move the jumps of every state that loops on every letter past targets with one successor on every letter.

    A target ``d`` whose letters all lead to ``u`` without marks accepts ``Σ·L(u)``; from a state ``q`` that
    reads every letter back to ``q``, jumping to ``u`` one letter later accepts the same words. Repeated while
    the new target again has one successor (at most once per state, so a loop of such states ends it).
    ``d`` disappears when nothing else leads to it.
    """
    waits = (t.delta == t.delta[:, :1]).all(1) & (t.marks == 0).all(1) & t.det
    ones = waits & (t.delta[:, 0] != np.arange(t.num_states))
    loops = (t.delta == np.arange(t.num_states)[:, None]).all(1)
    eps = [list(row) for row in t.eps]
    for q in np.flatnonzero(loops & ~t.det).tolist():
        row = []
        for d in eps[q]:
            for _ in range(t.num_states):
                if not ones[d]:
                    break
                d = int(t.delta[d, 0])
            row.append(d)
        eps[q] = sorted(set(row))
    return t if eps == t.eps else _with_eps(t, eps)
