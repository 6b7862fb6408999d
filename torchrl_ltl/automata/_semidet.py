"""From ω-automata to LDGBA tables: the deterministic case, semi-deterministic automata (subset construction
with explicit ε-jumps), semi-determinisation by breakpoints, and deterministic Emerson–Lei automata.

Every construction has a deterministic initial part and keeps the result *good for MDPs*: a strategy can
delay its ε-jump until it knows which one to take, because the runs it could have jumped to earlier stay
available (see :mod:`._gfm`; :func:`from_semi_deterministic_jumps` is kept only when certified).
Every ``limit`` argument bounds the number of states built: beyond it :class:`TooLarge` is raised.
"""

from __future__ import annotations

from collections.abc import Hashable

import numpy as np

from ._gfm import direct_simulation_tables
from ._inclusion import INCLUSION_MAX_EDGES, language_inclusion_tables
from ._omega import OmegaAutomaton
from ._tables import SINK, ClassTables, TooLarge, grow

__all__ = [
    "deterministic_part",
    "from_deterministic",
    "from_semi_deterministic",
    "from_semi_deterministic_jumps",
    "from_breakpoint",
    "from_deterministic_emerson_lei",
]


def _bits(mask: int):
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low


def _remap_marks(marks: int, inf: int, num_sets: int) -> int:
    """Marks over the sets of ``inf`` renumbered 0, 1, ...; sets beyond ``popcount(inf)`` hold on every edge."""
    out = 0
    for j, s in enumerate(_bits(inf)):
        if marks >> s & 1:
            out |= 1 << j
    used = inf.bit_count()
    return out | (((1 << num_sets) - 1) & ~((1 << used) - 1))


def from_deterministic(aut: OmegaAutomaton, limit: int | None = None) -> ClassTables:
    """A deterministic generalized Büchi automaton is already an LDGBA (no ε-jumps); missing edges go to the sink."""
    n = aut.num_states
    if limit is not None and n + 1 > limit:
        raise TooLarge(limit)
    inf = aut.inf_sets
    num_sets = max(1, inf.bit_count())
    delta = np.full((n + 1, aut.alphabet.num_classes), n, np.int64)
    marks = np.zeros_like(delta)
    remap = {}
    for q in range(n):
        for c, row in enumerate(aut.succ[q]):
            if row:
                delta[q, c] = row[0][0]
                m = row[0][1]
                if m not in remap:
                    remap[m] = _remap_marks(m, inf, num_sets)
                marks[q, c] = remap[m]
    return ClassTables(
        aut.alphabet, delta, marks, [[] for _ in range(n + 1)], np.ones(n + 1, bool), aut.initial, num_sets
    )


def deterministic_part(aut: OmegaAutomaton, useful: list[bool]) -> set[int] | None:
    """States reachable from an accepting component, if they are all deterministic (else None)."""
    comp, good = aut.accepting_components(0, aut.inf_sets)
    todo = [q for q in range(aut.num_states) if comp[q] in good]
    part = set(todo)
    while todo:
        q = todo.pop()
        if not aut.is_deterministic_state(q):
            return None
        for d in aut.successors(q):
            if useful[d] and d not in part:
                part.add(d)
                todo.append(d)
    return part


def _det_row(aut: OmegaAutomaton, q: int, useful: list[bool], inf: int, num_sets: int) -> list:
    """The row of deterministic state ``q`` for :func:`grow` (keys ``("D", state)``; dead successors: sink)."""
    return [
        (("D", r[0][0]), _remap_marks(r[0][1], inf, num_sets)) if r and useful[r[0][0]] else (SINK, 0)
        for r in aut.succ[q]
    ]


def _det_simulation(aut: OmegaAutomaton, states: list[int], useful: list[bool]) -> np.ndarray:
    """``sim[i, j]``: ``L(states[i]) ⊆ L(states[j])`` (decided exactly for small parts, else by direct simulation).

    For deterministic states the relation carries over to successors, which is what lets the subset
    construction drop a dominated state without losing a run it may have to jump to later.
    """
    n = len(states)
    index = {q: i for i, q in enumerate(states)}
    delta = np.full((n + 1, aut.alphabet.num_classes), n, np.int64)  # state n: the sink
    marks = np.zeros_like(delta)
    for i, q in enumerate(states):
        for c, row in enumerate(aut.succ[q]):
            if row and useful[row[0][0]]:
                delta[i, c] = index[row[0][0]]
                marks[i, c] = row[0][1]
    if (n + 1) ** 2 * aut.alphabet.num_classes <= INCLUSION_MAX_EDGES:
        inf = aut.inf_sets
        num_sets = max(1, inf.bit_count())
        remapped = np.vectorize(lambda m: _remap_marks(int(m), inf, num_sets), otypes=[np.int64])(marks)
        remapped[n] = 0
        return language_inclusion_tables(delta, remapped, num_sets)[:n, :n]
    return direct_simulation_tables(delta, marks, np.ones(n + 1, bool), n)[:n, :n]


def from_semi_deterministic(aut: OmegaAutomaton, limit: int | None = None) -> ClassTables | None:
    """Courcoubetis–Yannakakis: a subset construction for the initial part, with ε-jumps into the deterministic part.

    A subset state holds every state a run of ``aut`` can be in, deterministic-part states included, and
    offers one ε-jump to each deterministic-part state it holds. Since the subset keeps following the
    deterministic runs, jumping later to where a run has moved is as good as jumping early: that is what
    makes the result good for MDPs. A subset holding one deterministic state and nothing else is that state.

    Returns:
        The tables, or None when ``aut`` is not semi-deterministic (or not generalized Büchi).
    """
    if not aut.is_generalized_buchi:
        return None
    useful = aut.useful_states().tolist()
    part = deterministic_part(aut, useful)
    if part is None:
        return None
    inf = aut.inf_sets
    num_sets = max(1, inf.bit_count())
    det_states = sorted(part)
    sim = _det_simulation(aut, det_states, useful)
    index = {q: i for i, q in enumerate(det_states)}
    # dominated[i, j]: drop det_states[i] from a subset holding det_states[j] (ties: keep the smaller id).
    dominated = sim & (~sim.T | (np.arange(len(det_states))[None, :] < np.arange(len(det_states))[:, None]))
    np.fill_diagonal(dominated, False)

    def prune(states: frozenset[int]) -> frozenset[int]:
        held = [index[q] for q in states if q in part]
        if len(held) < 2:
            return states
        sub = dominated[np.ix_(held, held)].any(1)
        return states - {det_states[i] for i, drop in zip(held, sub, strict=True) if drop}

    def subset(states: frozenset[int]) -> Hashable:
        states = prune(states)
        if not states:
            return SINK
        if len(states) == 1 and next(iter(states)) in part:
            return ("D", next(iter(states)))
        return ("N", states)

    def expand(key: Hashable):
        kind, value = key
        if kind == "D":
            return True, _det_row(aut, value, useful, inf, num_sets), ()
        row = []
        for c in range(aut.alphabet.num_classes):
            nxt = frozenset(d for q in value for d, _ in aut.succ[q][c] if useful[d])
            row.append((subset(nxt), 0))
        return False, row, [("D", q) for q in sorted(value) if q in part]

    start = frozenset([aut.initial]) if useful[aut.initial] else frozenset()
    return grow(aut.alphabet, num_sets, subset(start), expand, limit)


def from_semi_deterministic_jumps(aut: OmegaAutomaton, limit: int | None = None) -> ClassTables | None:
    """A semi-deterministic automaton with its nondeterministic edges into the deterministic part turned into jumps.

    The initial part is the subset construction over the *initial* states only; each edge ``q --c--> d`` into
    the deterministic part becomes an ε-jump from ``q`` to a deterministic state that moves to ``d`` on ``c``
    and only to successors ``q`` also has (an existing state when one fits, else a fresh one). This is how
    Owl's automata look and it is often much smaller than :func:`from_semi_deterministic`, but a strategy
    must jump *before* reading the letter, so the result is only kept when :func:`gfm_certificate` holds.

    Returns:
        The tables, or None when ``aut`` is not semi-deterministic generalized Büchi.
    """
    if not aut.is_generalized_buchi:
        return None
    useful = aut.useful_states().tolist()
    part = deterministic_part(aut, useful)
    if part is None or aut.initial in part or not useful[aut.initial]:
        return None
    inf = aut.inf_sets
    num_sets = max(1, inf.bit_count())
    num_classes = aut.alphabet.num_classes
    det_states = sorted(part)
    none = -1
    det_succ = np.array(
        [[r[0][0] if r and useful[r[0][0]] else none for r in aut.succ[d]] for d in det_states], np.int64
    ).reshape(len(det_states), num_classes)

    def jump_rows(q: int) -> list[tuple[int, ...]]:
        """Rows (successor per class, -1 for the sink) of deterministic states covering q's edges into the part."""
        into = [sorted({d for d, _ in aut.succ[q][c] if d in part and useful[d]}) for c in range(num_classes)]
        allowed = np.zeros((len(det_states), num_classes), bool)
        for c in range(num_classes):
            allowed[:, c] = (det_succ[:, c] == none) | np.isin(det_succ[:, c], into[c])
        fits = np.flatnonzero(allowed.all(1) & (det_succ != none).any(1))
        todo = {(c, d) for c in range(num_classes) for d in into[c]}
        rows = []
        # Greedy cover of the edges by existing states, most edges first; fresh states for what is left.
        while todo:
            gain = [(sum((c, int(det_succ[i, c])) in todo for c in range(num_classes)), -i) for i in fits]
            best = max(gain, default=(0, 0))
            if best[0] == 0:
                break
            i = -best[1]
            rows.append(tuple(int(x) for x in det_succ[i]))
            todo -= {(c, int(det_succ[i, c])) for c in range(num_classes)}
        while todo:
            row = [none] * num_classes
            for c, d in sorted(todo):
                if row[c] == none:
                    row[c] = d
            rows.append(tuple(row))
            todo -= {(c, d) for c, d in enumerate(row) if d != none}
        return rows

    rows_of = {q: jump_rows(q) for q in range(aut.num_states) if useful[q] and q not in part}
    state_of_row: dict[tuple[int, ...], int] = {}
    for i in reversed(range(len(det_states))):
        state_of_row[tuple(int(x) for x in det_succ[i])] = det_states[i]

    def expand(key: Hashable):
        kind, value = key
        if kind == "D":
            return True, _det_row(aut, value, useful, inf, num_sets), ()
        if kind == "J":
            return True, [(("D", d), 0) if d != none else (SINK, 0) for d in value], ()
        row = []
        for c in range(num_classes):
            nxt = frozenset(d for q in value for d, _ in aut.succ[q][c] if useful[d] and d not in part)
            row.append((("N", nxt) if nxt else SINK, 0))
        jumps = []
        for q in sorted(value):
            for r in rows_of[q]:
                # An existing state with this row: jump to it (its marks then count), else to a fresh state.
                jumps.append(("D", state_of_row[r]) if r in state_of_row else ("J", r))
        return False, row, jumps

    return grow(aut.alphabet, num_sets, ("N", frozenset([aut.initial])), expand, limit)


def from_breakpoint(aut: OmegaAutomaton, limit: int | None = None) -> ClassTables | None:
    """Breakpoint semi-determinisation (Courcoubetis–Yannakakis style) of a generalized Büchi automaton.

    The initial part is the subset construction of ``aut``. The deterministic part holds breakpoint states
    ``(P, B, level)``: ``P`` the states reachable inside one accepting component since the jump, ``B`` those
    of ``P`` reached through an edge of set ``level`` since the last breakpoint. When ``B`` catches up with
    ``P`` every run has seen set ``level``: the edge is marked with ``level`` and the next level starts
    (round-robin, one acceptance set per original set, no degeneralisation).

    A subset ``S`` offers ε-jumps to ``(P, ∅, 0)`` for every ``P ⊆ S`` that a breakpoint state can reach
    from a singleton ``{p}`` of an accepting component. Any ``P ⊆ S`` is sound (an accepting breakpoint run
    holds an accepting run of ``aut`` from ``P``, by König's lemma) and singletons alone would give the
    language. Offering every reachable ``P`` is what makes the result good for MDPs: the ``P`` of a
    breakpoint run started earlier is still a jump target now, and acceptance from ``(P, B, level)`` does
    not depend on ``B`` and ``level`` (a tracker that starts later catches up with one that started
    earlier at every level), so delaying a jump loses nothing.

    Returns:
        The tables, or None when ``aut`` is not generalized Büchi.
    """
    if not aut.is_generalized_buchi:
        return None
    inf = aut.inf_sets
    levels = list(_bits(inf)) or [None]
    num_sets = len(levels)
    num_classes = aut.alphabet.num_classes
    useful = aut.useful_states()
    comp, good = aut.accepting_components(0, inf)
    members: dict[int, int] = {}
    for q in range(aut.num_states):
        if comp[q] in good and useful[q]:
            members[comp[q]] = members.get(comp[q], 0) | (1 << q)
    # Bitmask successor tables: anywhere (useful states), inside q's accepting component, and via each level.
    succ_any = [[0] * num_classes for _ in range(aut.num_states)]
    succ_in = [[0] * num_classes for _ in range(aut.num_states)]
    succ_lvl = [[[0] * num_sets for _ in range(num_classes)] for _ in range(aut.num_states)]
    for q in range(aut.num_states):
        inside = members.get(comp[q], 0)
        for c in range(num_classes):
            for d, m in aut.succ[q][c]:
                if useful[d]:
                    succ_any[q][c] |= 1 << d
                if inside >> d & 1:
                    succ_in[q][c] |= 1 << d
                    for i, s in enumerate(levels):
                        if s is None or m >> s & 1:
                            succ_lvl[q][c][i] |= 1 << d

    memo: dict[tuple[int, int], tuple[int, ...]] = {}

    def post(which: int, states: int) -> tuple[int, ...]:
        """Successor sets of ``states`` for every class: ``which`` -2 anywhere, -1 inside, i >= 0 via level i."""
        key = (which, states)
        if key not in memo:
            out = [0] * num_classes
            for q in _bits(states):
                row = succ_any[q] if which == -2 else succ_in[q] if which == -1 else [x[which] for x in succ_lvl[q]]
                out = [a | b for a, b in zip(out, row, strict=True)]
            memo[key] = tuple(out)
        return memo[key]

    singletons = [1 << q for q in range(aut.num_states) if comp[q] in good and useful[q]]
    seen = set(singletons)
    todo = list(singletons)
    while todo:
        for p2 in post(-1, todo.pop()):
            if p2 and p2 not in seen:
                seen.add(p2)
                todo.append(p2)
    targets = sorted(seen)

    def expand(key: Hashable):
        if key[0] == "N":
            s = key[1]
            row = [(("N", nxt) if nxt else SINK, 0) for nxt in post(-2, s)]
            return False, row, [("B", p, 0, 0) for p in targets if not p & ~s]
        _, p, b, level = key
        row = []
        p_in, b_in, p_lvl = post(-1, p), post(-1, b), post(level, p)
        for c in range(num_classes):
            p2 = p_in[c]
            if not p2:
                row.append((SINK, 0))
                continue
            b2 = b_in[c] | p_lvl[c]
            k, marks = level, 0
            while b2 == p2:
                marks |= 1 << k
                k = (k + 1) % num_sets
                b2 = post(k, p)[c]
                if k == level:
                    break
            if b2 == p2:
                b2 = 0
            row.append((("B", p2, b2, k), marks))
        return True, row, ()

    start = ("N", 1 << aut.initial) if useful[aut.initial] else SINK
    return grow(aut.alphabet, num_sets, start, expand, limit)


def _simple_components(aut: OmegaAutomaton) -> tuple[list[int], dict[int, int]]:
    """SCCs of ``aut`` whose acceptance, restricted to the sets seen inside, is one generalized Büchi condition.

    Inside a component only its own sets can recur: a ``Fin`` of an absent set holds, an ``Inf`` of one fails.
    When every disjunct that may still hold is ``Inf(I)`` for sets ``I`` that all include one ``I0``, the
    condition there is ``Inf(I0)`` (``I0`` empty: every cycle accepts; no disjunct left: none does).

    Returns:
        ``(comp, inf)``: the component of every state, and ``I0`` of every simple component (-1: rejecting).
    """
    comp = aut.sccs()
    seen: dict[int, int] = {}
    cyclic: set[int] = set()
    for q in range(aut.num_states):
        for row in aut.succ[q]:
            for d, m in row:
                if comp[d] == comp[q]:
                    cyclic.add(comp[q])
                    seen[comp[q]] = seen.get(comp[q], 0) | m
    simple: dict[int, int] = {}
    for c in set(comp):
        if c not in cyclic:
            simple[c] = -1  # no cycle: marks inside never recur
            continue
        present = seen.get(c, 0)
        feasible = [(fin & present, inf) for fin, inf in aut.acceptance if not inf & ~present]
        if any(fin for fin, _ in feasible):
            continue
        if not feasible:
            simple[c] = -1
            continue
        least = min((inf for _, inf in feasible), key=int.bit_count)
        if all(inf & least == least for _, inf in feasible):
            simple[c] = least
    return comp, simple


def from_deterministic_emerson_lei(aut: OmegaAutomaton, limit: int | None = None) -> ClassTables:
    """A deterministic automaton with any acceptance, made limit-deterministic by guessing the winning disjunct.

    States from which every reachable component is simple (see :func:`_simple_components`: its condition is
    one generalized Büchi condition) form the deterministic part as they are, each component with its own
    sets renumbered ``0, 1, ...``. The other states form the initial part, ``aut`` without marks. For every
    disjunct ``Fin(F) & Inf(I1) & ...`` of the acceptance and every component of ``aut`` without ``F``
    edges that holds a cycle through all ``I`` sets, a deterministic copy of that component (``F`` edges and
    exits lead to the sink, ``Ij`` becomes set ``j``) is offered by an ε-jump from each of its initial-part
    states. A strategy jumps once the run stays in such a component; deterministic initial part and copies
    make this good for MDPs.
    """
    comp, simple = _simple_components(aut)
    simple_sets = [inf.bit_count() for inf in simple.values() if inf > 0]
    num_sets = max([1] + [inf.bit_count() for _, inf in aut.acceptance] + simple_sets)
    parts = [(fin, inf) + aut.accepting_components(fin, inf) for fin, inf in aut.acceptance]
    # The deterministic part: states whose every reachable component is simple (reverse topological order).
    settled = [False] * aut.num_states
    order = sorted(range(aut.num_states), key=lambda q: comp[q])
    by_comp: dict[int, list[int]] = {}
    for q in order:
        by_comp.setdefault(comp[q], []).append(q)
    for c in sorted(by_comp):
        ok = c in simple and all(settled[d] or comp[d] == c for q in by_comp[c] for d in aut.successors(q))
        for q in by_comp[c]:
            settled[q] = ok

    def settled_row(q: int) -> list:
        inf = simple[comp[q]]
        row = []
        for r in aut.succ[q]:
            if not r:
                row.append((SINK, 0))
                continue
            d, m = r[0]
            if comp[d] != comp[q] or inf < 0:
                row.append((("I", d), 0))
            else:
                row.append((("I", d), _remap_marks(m, inf, num_sets)))
        return row

    def expand(key: Hashable):
        if key[0] == "I":
            q = key[1]
            if settled[q]:
                return True, settled_row(q), ()
            row = [(("I", r[0][0]), 0) if r else (SINK, 0) for r in aut.succ[q]]
            jumps = [("C", i, q) for i, (_, _, comp_i, good) in enumerate(parts) if comp_i[q] in good]
            return False, row, jumps
        _, i, q = key
        fin, inf, comp_i, _ = parts[i]
        row = []
        for r in aut.succ[q]:
            if r and not r[0][1] & fin and comp_i[r[0][0]] == comp_i[q]:
                row.append((("C", i, r[0][0]), _remap_marks(r[0][1], inf, num_sets)))
            else:
                row.append((SINK, 0))
        return True, row, ()

    return grow(aut.alphabet, num_sets, ("I", aut.initial), expand, limit)
