"""ε-jumps to every target whose language an initial-part state includes, decided exactly with Spot.

:func:`._jumps.add_covered_jumps` shows ``L(d) ⊆ L(q)`` by a least fixpoint over letter classes, which
misses the words on which ``q`` stays in the initial part for good and is accepted through jumps taken on
the way: in ``Ga | Gb | FGc | FGd`` the initial state loops on ``a & b`` and jumps to ``G(a & b)``, so
``L(Ga) ⊆ L(q)`` holds, yet no finite unfolding shows it. Here the inclusion is decided exactly: ``q``'s
automaton (jumps folded into edges) is semi-deterministic, so Spot complements it without determinising
(NCSB, :func:`spot.complement_semidet`, on its degeneralisation) and ``L(d) ⊆ L(q)`` iff ``d``'s
automaton does not meet the complement. Adding such a jump keeps the language and goodness for MDPs (a
strategy may ignore it); once added, the jump it covers is dropped by :func:`._jumps.drop_dominated_jumps`.
"""

from __future__ import annotations

import numpy as np
import spot

from ._guards import GuardPrinter
from ._inclusion import det_part_inclusion
from ._jumps import add_covered_jumps
from ._tables import ClassTables

__all__ = ["add_included_jumps", "MAX_CHECKS", "MAX_COMPLEMENTED", "MAX_COMPLEMENT_EDGES", "Allowance"]

#: At most this many (initial-part state, target) pairs are decided per call: each costs a Spot product
#: (the complement of a state is built once for all its targets).
MAX_CHECKS = 128
#: Complements are built until their edges add up to this many (per :class:`Allowance`): Spot's time
#: grows with them (1 to 4 µs an edge on Owl's corpus).
MAX_COMPLEMENT_EDGES = 40_000


class Allowance:
    """What is left of :data:`MAX_COMPLEMENT_EDGES` for one translation (shared by its calls)."""

    def __init__(self, edges: int = MAX_COMPLEMENT_EDGES) -> None:
        self.edges = edges


#: Spot's complement of a semi-deterministic automaton grows exponentially with its deterministic part
#: (degeneralised): inclusions are decided only where that part has at most this many states.
MAX_COMPLEMENTED = 12


def _folded(t: ClassTables) -> spot.twa_graph:
    """The tables as one Spot automaton, every ε-jump ``q -> e`` folded into ``q``'s edges (initial state unset)."""
    printer = GuardPrinter(t.alphabet.aps)
    class_bdd = [printer.bdd(t.alphabet.letter_class == c) for c in range(t.alphabet.num_classes)]
    aut = printer.twa
    aut.new_states(t.num_states)
    aut.set_generalized_buchi(t.num_sets)
    sink = t.sink()
    for q in range(t.num_states):
        guards: dict[tuple[int, int], object] = {}
        for src in [q] + list(t.eps[q]):
            for c, (dst, m) in enumerate(zip(t.delta[src].tolist(), t.marks[src].tolist(), strict=True)):
                if dst == sink:
                    continue
                key = (dst, m)
                guards[key] = guards[key] | class_bdd[c] if key in guards else class_bdd[c]
        for (dst, m), cond in guards.items():
            aut.new_edge(q, dst, cond, [s for s in range(t.num_sets) if m >> s & 1])
    return aut


def _reach_matrix(t: ClassTables) -> np.ndarray:
    """``reach[p, q]``: ``q`` can be reached from ``p`` by letters and ε-jumps (``p`` itself included)."""
    n = t.num_states
    reach = np.eye(n, dtype=bool)
    reach[np.repeat(np.arange(n), t.delta.shape[1]), t.delta.ravel()] = True
    for q, row in enumerate(t.eps):
        reach[q, row] = True
    while True:
        nxt = (reach.astype(np.uint8) @ reach.astype(np.uint8)) > 0
        if (nxt == reach).all():
            return reach
        reach = nxt


def add_included_jumps(t: ClassTables, allowance: Allowance | None = None, max_checks: int = MAX_CHECKS) -> ClassTables:
    """:func:`._jumps.add_covered_jumps`, then a jump ``q -> d`` for every jump target ``d`` with ``L(d) ⊆ L(q)``.

    Returns ``t`` itself when Spot shows no inclusion beyond the least fixpoint's.

    Only initial-part states whose deterministic part (the states their jumps and edges reach) has at most
    :data:`MAX_COMPLEMENTED` states times acceptance sets are looked at, while ``allowance`` lasts, and at
    most ``max_checks`` pairs left open by the least fixpoint and by transitivity are decided (initial-part
    states in order).

    Examples:
        >>> import spot
        >>> from torchrl_ltl.automata._semidet import from_semi_deterministic
        >>> from torchrl_ltl.automata._spot import read_twa
        >>> from torchrl_ltl.automata._tables import reduce_tables
        >>> twa = spot.translate("FG(a | (b M !a))", "GeneralizedBuchi", "deterministic", "medium")
        >>> t = add_covered_jumps(reduce_tables(from_semi_deterministic(read_twa(twa, ("a", "b")))))
        >>> sum(map(len, add_included_jumps(t).eps)) > sum(map(len, t.eps))
        True
    """
    allowance = Allowance() if allowance is None else allowance
    given, t = t, add_covered_jumps(t)
    targets = sorted({d for row in t.eps for d in row})
    if not targets:
        return given
    sink = t.sink()
    incl = det_part_inclusion(t)
    # Targets with larger languages first: once one is included in L(q), so is every target it includes.
    order = sorted((d for d in targets if d != sink), key=lambda d: -int(incl[targets, d].sum()))
    eps = [list(row) for row in t.eps]
    known = [
        {d: True for d in targets if any(incl[d, e] for e in t.eps[q])} | {d: True for d in t.eps[q]}
        for q in range(t.num_states)
    ]
    aut: spot.twa_graph | None = None
    reach: np.ndarray | None = None
    runs: dict[int, spot.twa_graph] = {}
    checks = 0
    for q in np.flatnonzero(~t.det).tolist():
        known_q = known[q]
        if all(d in known_q for d in order) or checks >= max_checks or allowance.edges <= 0:
            continue
        if reach is None:
            reach = _reach_matrix(t) & t.det[None, :]
            if sink is not None:
                reach[:, sink] = False
        if int(reach[q].sum()) * t.num_sets > MAX_COMPLEMENTED:
            continue
        if aut is None:
            aut = _folded(t)
        aut.set_init_state(q)
        try:
            complement = spot.complement_semidet(spot.degeneralize_tba(aut) if t.num_sets > 1 else aut)
        except RuntimeError:  # Spot found the folded automaton not semi-deterministic: no inclusion shown
            continue
        allowance.edges -= complement.num_edges()
        for d in order:
            if d in known_q or checks >= max_checks:
                continue
            if d not in runs:
                runs[d] = spot.make_twa_graph(aut, spot.twa_prop_set.all())
                runs[d].set_init_state(d)
            checks += 1
            included = not runs[d].intersects(complement)
            # Inclusion is transitive: what d includes is in L(q) too; what includes d is not, if d is not.
            for e in targets:
                if e not in known_q and (incl[e, d] if included else incl[d, e]):
                    known_q[e] = included
            known_q[d] = included
        eps[q] = sorted(d for d, included in known_q.items() if included)
    if all(len(a) == len(b) for a, b in zip(eps, t.eps, strict=True)):
        return given  # nothing beyond the least fixpoint (whose result the caller has already tried)
    return ClassTables(t.alphabet, t.delta, t.marks, [sorted(row) for row in eps], t.det, t.initial, t.num_sets)
