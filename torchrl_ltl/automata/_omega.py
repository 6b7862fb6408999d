"""Explicit ω-automata over letter classes: the working form of every construction in this package.

The alphabet is every label bitmask over the propositions (up to 2**16 letters). Constructions do not need
to look at letters one by one: letters that no edge guard tells apart form one *class*, and automata are
built over classes, then expanded to the full ``[Q, 2**|AP|]`` tables at the end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._graph import strongly_connected_components

__all__ = ["Alphabet", "OmegaAutomaton"]


@dataclass(frozen=True)
class Alphabet:
    """Propositions and the partition of their letters into classes.

    Attributes:
        aps: proposition names in bit order.
        letter_class: int ``[2**len(aps)]``, the class of each letter.
        representative: int ``[num_classes]``, one letter of each class.
    """

    aps: tuple[str, ...]
    letter_class: np.ndarray
    representative: np.ndarray

    @property
    def num_classes(self) -> int:
        return int(self.representative.shape[0])

    @classmethod
    def from_classes(cls, aps: Sequence[str], classes: np.ndarray) -> Alphabet:
        """Classes given as any integer label per letter, renumbered by their first letter."""
        _, first, inverse = np.unique(classes, return_index=True, return_inverse=True)
        order = np.argsort(first)
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        return cls(tuple(aps), rank[inverse.ravel()].astype(np.int64), np.sort(first).astype(np.int64))


@dataclass
class OmegaAutomaton:
    """A nondeterministic transition-based ω-automaton with acceptance in disjunctive normal form.

    Attributes:
        alphabet: the letters and their classes.
        initial: the initial state.
        succ: ``succ[q][c]`` is a sorted tuple of ``(dst, marks)`` pairs (``marks`` a bitmask of sets).
        num_sets: number of acceptance sets used by the marks (at least 1).
        acceptance: disjuncts ``(fin, inf)``: a run is accepting when, for some disjunct, it sees no set of
            ``fin`` infinitely often and every set of ``inf`` infinitely often. Generalized Büchi is the
            single disjunct ``(0, all sets)``; the empty tuple accepts nothing.
    """

    alphabet: Alphabet
    initial: int
    succ: list[list[tuple[tuple[int, int], ...]]]
    num_sets: int
    acceptance: tuple[tuple[int, int], ...]

    @property
    def num_states(self) -> int:
        return len(self.succ)

    @property
    def is_generalized_buchi(self) -> bool:
        return len(self.acceptance) == 1 and self.acceptance[0][0] == 0

    @property
    def inf_sets(self) -> int:
        """The sets of the generalized Büchi condition (only meaningful when :attr:`is_generalized_buchi`)."""
        return self.acceptance[0][1]

    def is_deterministic_state(self, q: int) -> bool:
        return max(map(len, self.succ[q]), default=0) <= 1

    def successors(self, q: int) -> set[int]:
        return {dst for row in self.succ[q] for dst, _ in row}

    def sccs(self) -> list[int]:
        """Component id of every state (reverse topological order)."""
        return strongly_connected_components([sorted(self.successors(q)) for q in range(self.num_states)])

    def accepting_components(self, fin: int, inf: int) -> tuple[list[int], set[int]]:
        """SCCs of the graph without ``fin``-marked edges, and those holding a cycle that sees every ``inf`` set.

        Returns:
            ``(comp, accepting)``: component of every state in the ``fin``-free graph, accepting component ids.
        """
        succ = [sorted({d for row in self.succ[q] for d, m in row if not m & fin}) for q in range(self.num_states)]
        comp = strongly_connected_components(succ)
        seen: dict[int, int] = {}
        for q in range(self.num_states):
            for row in self.succ[q]:
                for d, m in row:
                    if not m & fin and comp[d] == comp[q]:
                        seen[comp[q]] = seen.get(comp[q], 0) | m
        # A component accepts if it has an internal edge (it is a real cycle) and covers ``inf``.
        return comp, {c for c, m in seen.items() if m & inf == inf}

    def useful_states(self) -> np.ndarray:
        """bool ``[Q]``: states from which some accepting run exists."""
        useful = np.zeros(self.num_states, bool)
        for fin, inf in self.acceptance:
            comp, good = self.accepting_components(fin, inf)
            useful |= np.array([c in good for c in comp], bool)
        pred: list[list[int]] = [[] for _ in range(self.num_states)]
        for q in range(self.num_states):
            for d in self.successors(q):
                pred[d].append(q)
        todo = list(np.flatnonzero(useful))
        while todo:
            d = todo.pop()
            for q in pred[d]:
                if not useful[q]:
                    useful[q] = True
                    todo.append(q)
        return useful
