"""Merging language-equivalent states of the deterministic part, where every state keeps its language.

Bisimulation (:func:`._tables.reduce_tables`) merges only states that no run tells apart; Spot's
translations and our constructions leave states that accept the same words but track different
obligations (``G(a | Gb | (!b U (c | ...)))``: twelve states in Spot's deterministic automaton, five
languages). Redirecting the edges into ``q`` to an equivalent ``p`` is not always sound for Büchi
acceptance: a cycle through the redirected edge may miss the marks that the cycle through ``q`` saw. So
each merge is checked: the old and the new automaton are run side by side from every pair ``(s, image
of s)`` and the merge is kept only if no reachable cycle is accepting on one side and rejecting on the
other (:func:`_same_languages`). Since every deterministic-part state keeps its language, so does every
initial-part state, and ε-jumps redirected to an equivalent target accept what they did; whether delayed
jumps still lose nothing is checked by the caller's certificate, which rests on languages only.
"""

from __future__ import annotations

import numpy as np

from ._inclusion import INCLUSION_MAX_EDGES, _accepting_cycle_nodes, det_part_inclusion
from ._tables import ClassTables, reduce_tables

__all__ = ["distinct_languages", "merge_equivalent_states", "MAX_FAILED_IN_A_ROW", "MAX_MERGE_TRIES"]

#: Merges tried per automaton (each costs a product of the automaton with its merged copy).
MAX_MERGE_TRIES = 200
#: Tries stop after this many failed ones in a row. On Owl's corpus successful merges came at most 9 tries apart
#: in the results kept; where all fail (products of ``GF`` trackers, every state of one language) the tries
#: grow with the square of the class.
MAX_FAILED_IN_A_ROW = 20


def _same_languages(
    delta: np.ndarray, marks: np.ndarray, new_delta: np.ndarray, starts: np.ndarray, num_sets: int
) -> bool:
    """Whether, for every ``(s, t)`` of ``starts``, ``s`` in ``(delta, marks)`` and ``t`` in ``(new_delta, marks)``
    accept the same words (both closed deterministic automata over the same states and letter classes)."""
    n, num_classes = delta.shape
    nodes = np.unique(starts[:, 0] * n + starts[:, 1])
    seen = np.zeros(n * n, bool)
    seen[nodes] = True
    frontier = nodes
    while frontier.size:
        x, y = frontier // n, frontier % n
        nxt = np.unique((delta[x] * n + new_delta[y]).ravel())
        frontier = nxt[~seen[nxt]]
        seen[frontier] = True
    reach = np.flatnonzero(seen)
    index = np.full(n * n, -1, np.int64)
    index[reach] = np.arange(reach.size)
    x, y = reach // n, reach % n
    succ = index[delta[x] * n + new_delta[y]]
    left, right = marks[x], marks[y]
    start_ids = index[starts[:, 0] * n + starts[:, 1]]
    for one, other in ((left, right), (right, left)):
        for j in range(num_sets):
            bad = _accepting_cycle_nodes(succ, (other >> j & 1) == 0, one, num_sets)
            if bad[start_ids].any():
                return False
    return True


def distinct_languages(t: ClassTables) -> int | None:
    """How many languages the deterministic-part states other than the sink accept (None: not decided exactly).

    For a deterministic ``t`` this bounds every deterministic automaton of its language from below: the state
    a word leads to accepts what the rest of the word must satisfy, whichever automaton runs it.
    """
    part = np.flatnonzero(t.det)
    if part.size**2 * t.alphabet.num_classes > INCLUSION_MAX_EDGES:
        return None
    incl = det_part_inclusion(t)
    equal = incl & incl.T
    sink = t.sink()
    return len({tuple(np.flatnonzero(equal[q]).tolist()) for q in part.tolist() if q != sink})


def merge_equivalent_states(t: ClassTables, max_tries: int = MAX_MERGE_TRIES) -> ClassTables:
    """``t`` with language-equivalent deterministic-part states merged wherever the languages stay (then reduced).

    A whole class is first tried at once, merged into its first state (breadth-first order from the initial
    state); then states are merged one at a time into any other state of their class, each merge checked by
    :func:`_same_languages`, at most ``max_tries`` checks in all and none after :data:`MAX_FAILED_IN_A_ROW`
    failed ones in a row. Tables whose
    deterministic part is too large for exact inclusion (:data:`._inclusion.INCLUSION_MAX_EDGES`) are returned
    as they are.
    """
    part = np.flatnonzero(t.det)
    if part.size < 2 or part.size**2 * t.alphabet.num_classes > INCLUSION_MAX_EDGES:
        return t
    incl = det_part_inclusion(t)
    equal = incl & incl.T
    n = t.num_states
    sink = t.sink()
    is_det = t.det.copy()
    if sink is not None:
        is_det[sink] = False  # everything reaching only the sink was trimmed into it: nothing to merge with
    classes: dict[int, list[int]] = {}
    for q in np.flatnonzero(is_det).tolist():
        rep = int(np.flatnonzero(equal[q] & is_det)[0])
        classes.setdefault(rep, []).append(q)
    groups = [members for members in classes.values() if len(members) > 1]
    if not groups:
        return t
    image = np.arange(n)
    # The deterministic part is closed: the check runs on it alone, with the initial part's rows left out.
    local = np.full(n, -1, np.int64)
    local[part] = np.arange(part.size)
    delta = local[t.delta[part]]
    marks = t.marks[part]
    starts = np.stack([np.arange(part.size), np.arange(part.size)], 1)
    tries = failed = 0

    def keeps(img: np.ndarray) -> bool:
        nonlocal tries, failed
        tries += 1
        moved = local[img[part]]
        kept = _same_languages(delta, marks, moved[delta], np.stack([starts[:, 0], moved], 1), t.num_sets)
        failed = 0 if kept else failed + 1
        if failed >= MAX_FAILED_IN_A_ROW:
            tries = max_tries
        return kept

    for members in groups:
        whole = image.copy()
        whole[np.isin(image, members[1:])] = members[0]
        if tries < max_tries and keeps(whole):
            image = whole
    # Then one state at a time, into any other state of its class: which way a merge keeps the languages
    # depends on the marks along the cycles through the redirected edges.
    changed = True
    while changed and tries < max_tries:
        changed = False
        for members in groups:
            for q in members:
                others = [p for p in members if p != q and image[p] == p]
                if image[q] != q or not others:
                    continue
                for p in others:
                    if tries >= max_tries:
                        break
                    img = image.copy()
                    img[image == q] = p
                    if keeps(img):
                        image, changed = img, True
                        break
    if (image == np.arange(n)).all():
        return t
    eps = [sorted({int(image[d]) for d in row}) for row in t.eps]
    merged = ClassTables(t.alphabet, image[t.delta], t.marks, eps, t.det, int(image[t.initial]), t.num_sets)
    return reduce_tables(merged)
