"""The union of the disjuncts' LDGBAs: language, structure and goodness for MDPs, and where it wins."""

from __future__ import annotations

import pytest
import spot

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.automata._spot import formula_aps
from torchrl_ltl.automata._tables import reduce_tables
from torchrl_ltl.automata._translate import _certified, ldgba_tables_from_formula
from torchrl_ltl.automata._union import disjunct_splits, union_tables

PAIRS = [
    ("Ga", "Gb"),
    ("G(a | Xb)", "FG c"),
    ("GF a", "FG b"),
    ("F a & G b", "G(c -> F d)"),
    ("a U b", "G(b | F c)"),
    ("FG(a | ((b) M (!a)))", "GF(a & XXb)"),
]
RANDOM = list(dict.fromkeys(str(f) for f in spot.randltl(["a", "b", "c"], 60, seed=17, tree_size=(5, 14))))


def _union(formulas: list[str]) -> LDGBA:
    f = spot.formula.Or([spot.formula(x) for x in formulas])
    # The disjunction may simplify a proposition away (``a | !a``): the parts need all of theirs.
    aps = tuple(sorted({p for x in formulas for p in formula_aps(spot.formula(x))}))
    parts = [ldgba_tables_from_formula(spot.formula(x), aps, split=False) for x in formulas]
    tables = reduce_tables(union_tables(parts))
    assert _certified(tables)
    return LDGBA._from_class_tables(tables, str(f))


@pytest.mark.parametrize("left, right", PAIRS)
def test_union_of_two_ldgbas(left, right, check):
    aut = _union([left, right])
    check(aut.formula, aut)


def test_union_of_random_formulas(check):
    for left, right in zip(RANDOM[::2], RANDOM[1::2], strict=False):
        aut = _union([left, right])
        check(aut.formula, aut)


def test_only_safety_disjunctions_are_distributed_over():
    splits = disjunct_splits(spot.formula("(Ga | Gb) & (Fc | GFd) & GFe"))
    assert [[str(d) for d in split] for split in splits] == [["Ga & (Fc | GFd) & GFe", "Gb & (Fc | GFd) & GFe"]]
    assert disjunct_splits(spot.formula("Ga | Gb")) == []
    assert disjunct_splits(spot.formula("(Fa | Gb) & GFc")) == []


def test_committing_to_a_safety_disjunct_beats_the_product(check):
    # Owl: 16 states. The product of the tracker of Ga | Gb | Gc (7 states) with the three states of the rest
    # needs 21; committing to one of Ga, Gb, Gc in each deterministic component needs 7 + 3 * 2.
    formula = "((Ga | Gb | Gc) & (FG!d | GFe | GF!f) & (FGf | GFd | GFe))"
    aut = LDGBA.from_ltl(formula)
    assert aut.num_states - (aut.sink is not None) == 13
    check(formula, aut)
