"""The SAT-minimised deterministic Büchi automaton: smaller where bisimulation cannot merge, same language."""

from __future__ import annotations

import pytest
import spot

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.automata._minimal_dba import SAT_MAX_STATES, SAT_MIN_RESULT, minimal_dba

# Owl's sizes for these (its corpus): each is a recurrence formula whose translation keeps
# language-equivalent, non-bisimilar states.
SHRUNK = {
    "G(Fa | ((b) R (c)))": 2,
    "G(Fa | ((b) U (c)))": 2,
    "G(a | F(b & Xb))": 3,
    "G(a | Fb | XFc)": 2,
    "G(Ga | (Fb & G(b | c)))": 4,
}


@pytest.mark.parametrize("formula, size", sorted(SHRUNK.items()))
def test_the_minimised_automaton_is_as_small_as_owls_and_equivalent(formula, size):
    aut = LDGBA.from_ltl(formula)
    assert aut.num_states - (aut.sink is not None) == size
    assert aut.num_eps == 0
    assert spot.are_equivalent(aut.to_spot(), spot.formula(formula))


def test_no_minimisation_outside_its_reach():
    aps = ("a", "b", "c")
    # Persistence: no deterministic Büchi automaton exists, so the minimiser is not asked.
    assert minimal_dba(spot.formula("FG a"), aps, smaller_than=3) is None
    # Nothing smaller than one state.
    assert minimal_dba(spot.formula("GF a"), aps, smaller_than=1) is None
    # Already minimal: a request for fewer states than the minimum finds none.
    assert minimal_dba(spot.formula("G(Ga | (Fb & G(b | c)))"), aps, smaller_than=4) is None
    # Small results are not given to the minimiser, even where a smaller automaton exists (4 -> 2 states).
    assert minimal_dba(spot.formula("G(Fa | ((b) R (c)))"), aps, smaller_than=4) is not None
    assert minimal_dba(spot.formula("G(Fa | ((b) R (c)))"), aps, smaller_than=SAT_MIN_RESULT - 1) is None
    # Far above what the minimiser starts from: Spot's translation is not even asked for.
    assert minimal_dba(spot.formula("G(Fa | ((b) R (c)))"), aps, smaller_than=2 * SAT_MAX_STATES + 1) is None
