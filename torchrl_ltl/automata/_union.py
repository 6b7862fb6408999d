"""The LDGBA of a disjunction from LDGBAs of its disjuncts: one deterministic tracker, a jump into each disjunct.

For ``φ1 | ... | φk`` with LDGBAs ``A1, ..., Ak``, the initial part runs all of them side by side, each
``Ai`` in whichever state it is, initial or deterministic part, without marks. From a tuple ``(s1, ..., sk)``
it offers, for every ``i``, the jumps of ``si`` in ``Ai``, or ``si`` itself when it is in the deterministic
part of ``Ai``; the deterministic part is the disjoint union of those of the ``Ai``. A word of ``φi`` is accepted
through the jump ``Ai`` takes, so the language is the union. Delaying a jump loses nothing when it loses nothing
in ``Ai``: the tracker still offers whatever ``Ai`` offers later, so the good-for-MDPs certificate of each ``Ai``
carries over (the caller checks it on the result).

Where one conjunct of a formula is a disjunction, the formula is distributed over it first:
``(Ga | Gb | Gc) & P`` becomes ``(Ga & P) | (Gb & P) | (Gc & P)``. The tracker then follows which of ``Ga``,
``Gb``, ``Gc`` still hold, and each deterministic component commits to one of them: three copies of the
components of ``P`` where a product with the tracker of ``Ga | Gb | Gc`` needs seven.
"""

from __future__ import annotations

from collections.abc import Hashable

import numpy as np
import spot

from ._omega import Alphabet
from ._tables import SINK, ClassTables, grow

__all__ = ["disjunct_splits", "union_tables", "MAX_DISJUNCTS"]

#: Disjunctions of more disjuncts are not split (one translation per disjunct, and a product of trackers).
MAX_DISJUNCTS = 4


def disjunct_splits(formula: spot.formula) -> list[list[spot.formula]]:
    """Ways to write a conjunction as a disjunction by distributing it over one of its conjuncts.

    Only conjuncts that are disjunctions of at most :data:`MAX_DISJUNCTS` safety formulas are distributed
    over: there the tracker follows which disjuncts still hold and the deterministic components commit to one.
    Other splits (a top-level ``|``, disjunctions of recurrence formulas) made two of Owl's 785 formulas one
    state smaller at a quarter more time in all.
    """
    if formula.kind() != spot.op_And:
        return []
    splits = []
    conjuncts = list(formula)
    for i, c in enumerate(conjuncts):
        if c.kind() == spot.op_Or and c.size() <= MAX_DISJUNCTS and all(d.is_syntactic_safety() for d in c):
            rest = conjuncts[:i] + conjuncts[i + 1 :]
            splits.append([spot.formula.And([d, *rest]) for d in c])
    return splits


def _common_alphabet(parts: list[ClassTables]) -> tuple[Alphabet, list[np.ndarray]]:
    """The coarsest classes refining every part's, and for each part the class of its own each new class maps to."""
    labels = np.zeros_like(parts[0].alphabet.letter_class)
    for t in parts:
        _, labels = np.unique(labels * (t.alphabet.num_classes + 1) + t.alphabet.letter_class, return_inverse=True)
        labels = labels.ravel()
    alphabet = Alphabet.from_classes(parts[0].alphabet.aps, labels)
    return alphabet, [t.alphabet.letter_class[alphabet.representative] for t in parts]


def union_tables(parts: list[ClassTables], limit: int | None = None) -> ClassTables:
    """The LDGBA of the union of the languages of ``parts`` (LDGBA tables over the same propositions).

    Raises:
        TooLarge: more than ``limit`` states.
    """
    alphabet, maps = _common_alphabet(parts)
    num_sets = max(t.num_sets for t in parts)
    deltas = [t.delta[:, m] for t, m in zip(parts, maps, strict=True)]
    # A part with fewer sets sees the missing ones on every edge (they hold wherever its own do).
    marks = [
        t.marks[:, m] | (((1 << num_sets) - 1) & ~((1 << t.num_sets) - 1)) for t, m in zip(parts, maps, strict=True)
    ]
    sinks = [t.sink() for t in parts]

    def live(i: int, s: int) -> bool:
        return s != sinks[i]

    def tracker(states: tuple[int, ...]) -> Hashable:
        alive = [i for i, s in enumerate(states) if live(i, s)]
        if not alive:
            return SINK
        if len(alive) == 1 and parts[alive[0]].det[states[alive[0]]]:
            return ("D", alive[0], states[alive[0]])  # one run left, and it is deterministic: it is that state
        return ("N", states)

    def det_key(i: int, s: int) -> Hashable:
        return ("D", i, s) if live(i, s) else SINK

    def expand(key: Hashable):
        if key[0] == "D":
            _, i, s = key
            row = [(det_key(i, int(d)), int(m)) for d, m in zip(deltas[i][s], marks[i][s], strict=True)]
            return True, row, ()
        states = key[1]
        row = [
            (tracker(tuple(int(deltas[i][s, c]) for i, s in enumerate(states))), 0) for c in range(alphabet.num_classes)
        ]
        jumps: list[Hashable] = []
        for i, s in enumerate(states):
            if not live(i, s):
                continue
            jumps.extend([("D", i, s)] if parts[i].det[s] else [("D", i, e) for e in parts[i].eps[s]])
        return False, row, jumps

    return grow(alphabet, num_sets, tracker(tuple(t.initial for t in parts)), expand, limit)
