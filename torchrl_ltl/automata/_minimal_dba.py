"""The smallest deterministic Büchi automaton of a small recurrence formula, found by Spot's SAT-based minimiser.

Spot's translations and our reductions merge only bisimilar states, so a deterministic result can keep
states that are language-equivalent but not bisimilar: ``G(Fa | (b R c))`` is ``G(!c -> Fa)``, a
two-state automaton, where the translations give four. Spot's ``sat_minimize`` searches for the smallest
deterministic automaton of the same language with one Büchi set, and a deterministic automaton is an LDGBA
without ε-jumps. A deterministic Büchi automaton exists only for recurrence properties (Manna–Pnueli
classes up to ``R``), so the search is tried only on formulas of the syntactic recurrence class.
The SAT problem grows quickly with the size of the automaton it starts from, so only small deterministic
Büchi automata are given to it.
"""

from __future__ import annotations

import spot

from ._budget import Budget
from ._semidet import from_deterministic
from ._spot import read_twa
from ._tables import ClassTables, reduce_tables

__all__ = ["minimal_dba", "SAT_MAX_STATES", "SAT_MIN_RESULT"]

#: Deterministic automata of at most this many states are given to the SAT-based minimiser. On Owl's corpus
#: those of up to 7 states take at most 0.2 s; proving that an 8-state one (``GF(a & XXXb)``) is minimal ran
#: for more than 5 s.
SAT_MAX_STATES = 7
#: Results with fewer states are not given to the minimiser: on Owl's corpus it made none of the 261 results
#: of 2 or 3 states smaller (of 14 it made smaller, none had fewer than 4), at 0.7 ms a formula.
SAT_MIN_RESULT = 4


def minimal_dba(
    formula: spot.formula,
    aps: tuple[str, ...],
    smaller_than: int,
    budget: Budget | None = None,
    det: spot.twa_graph | None = None,
) -> ClassTables | None:
    """A deterministic LDGBA of ``formula`` with fewer than ``smaller_than`` states (sink excluded), or None.

    None when the formula is not of the syntactic recurrence class, when ``smaller_than`` is below
    :data:`SAT_MIN_RESULT` or far above what the
    minimiser starts from (more than ``2 * SAT_MAX_STATES``), when Spot's deterministic automaton is not a
    Büchi automaton of at most :data:`SAT_MAX_STATES` states, or when no smaller one exists. ``det``: Spot's
    deterministic automaton of ``formula`` (``"generic", "deterministic"``), when already translated.
    """
    # The syntactic class is read off the formula at no cost (``spot.mp_class`` may translate and determinise);
    # it covers every formula of Owl's corpus that the minimiser made smaller.
    # Our result is rarely far above Spot's deterministic automaton, so one far above SAT_MAX_STATES means Spot's
    # is too: its translation (slow on long formulas) is not asked for.
    if not SAT_MIN_RESULT <= smaller_than <= 2 * SAT_MAX_STATES or not formula.is_syntactic_recurrence():
        return None
    if budget is not None:
        budget.check()
    # Spot's bound is on the automaton before its simplifications, which often halve it.
    if det is None:
        det = spot.translate(
            formula, "generic", "deterministic", "medium", xargs=f"det-max-states={4 * SAT_MAX_STATES}"
        )
    # Only a deterministic Büchi automaton is minimised: turning generalized or other acceptance into one Büchi
    # set is a far larger SAT problem (an 8-state automaton with three sets ran for minutes).
    if not spot.is_deterministic(det) or det.num_states() > SAT_MAX_STATES or not det.acc().is_buchi():
        return None
    # Up to smaller_than states, one more than wanted: the minimiser's automata are complete, so they may hold a
    # rejecting sink, which is not counted.
    small = spot.sat_minimize(det, acc="Inf(0)", max_states=smaller_than)
    if small is None:
        return None
    tables = reduce_tables(from_deterministic(read_twa(small, aps)))
    return tables if tables.size() < smaller_than else None
