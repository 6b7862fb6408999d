"""Jumps added where Spot shows ``L(d) ⊆ L(q)``: fewer states than the least fixpoint finds, same language."""

from __future__ import annotations

import pytest
import spot

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.automata._hoa import folded_twa
from torchrl_ltl.automata._included_jumps import Allowance, add_included_jumps
from torchrl_ltl.automata._jumps import add_covered_jumps, drop_dominated_jumps
from torchrl_ltl.automata._semidet import from_semi_deterministic
from torchrl_ltl.automata._spot import formula_aps, read_twa
from torchrl_ltl.automata._tables import reduce_tables


def subset_tables(formula: str):
    f = spot.formula(formula)
    twa = spot.translate(f, "GeneralizedBuchi", "deterministic", "medium")
    return reduce_tables(from_semi_deterministic(read_twa(twa, formula_aps(f))))


def shrunk(tables):
    return reduce_tables(drop_dominated_jumps(reduce_tables(tables)))


@pytest.mark.parametrize("formula", ["FG(a | (b M !a))", "FGa | (a & FGb) | (c & FGd) | (FGc & GFa)"])
def test_included_jumps_beat_the_least_fixpoint(formula, check):
    tables = subset_tables(formula)
    covered = shrunk(add_covered_jumps(tables))
    included = shrunk(add_included_jumps(tables))
    # The subset construction's states stay in the initial part on words that they accept through jumps
    # taken on the way: the least fixpoint cannot show such inclusions, Spot's complement can.
    assert included.size() < covered.size()
    check(formula, LDGBA._from_class_tables(included, formula))


@pytest.mark.parametrize("formula", ["FG(a | (b M !a))", "FGa | (a & FGb) | (c & FGd) | (FGc & GFa)"])
def test_included_jumps_are_only_added_where_included(formula):
    tables = add_covered_jumps(subset_tables(formula))
    added = add_included_jumps(tables)
    assert any(len(a) > len(b) for a, b in zip(added.eps, tables.eps, strict=True))
    aut = LDGBA._from_class_tables(tables, None)
    t = aut.to_tensors()
    for q, row in enumerate(added.eps):
        for d in set(row) - set(tables.eps[q]):
            source = folded_twa(aut.aps, t.delta.numpy(), t.marks.numpy(), t.eps.numpy(), q, aut.num_sets)
            target = folded_twa(aut.aps, t.delta.numpy(), t.marks.numpy(), t.eps.numpy(), d, aut.num_sets)
            assert spot.contains(source, target), (q, d)


def test_an_empty_allowance_adds_nothing_beyond_the_least_fixpoint():
    tables = subset_tables("FGa | (a & FGb) | (c & FGd) | (FGc & GFa)")
    assert add_included_jumps(tables, Allowance(0)) is tables
    assert add_included_jumps(tables) is not tables


def test_translation_is_not_larger_than_owl_on_persistence_disjunctions():
    # Owl's ltl2ldgba sizes (benchmarks/data/owl-ldgba-sizes.json), sink not counted.
    for formula, owl in [("(Ga | Gb | FGc | FGd)", 8), ("(Ga | Gb | Gc | FGd | FGe | FGf)", 14)]:
        aut = LDGBA.from_ltl(formula)
        assert aut.num_states - (aut.sink is not None) <= owl, formula


def test_a_result_does_not_depend_on_the_translations_before(check):
    # Spot's BDD variables belong to the automata that registered them: BDDs kept across translations gave
    # this formula 6 states instead of 4 (Owl's size, and ours when translated first) after Owl's corpus.
    import json
    from pathlib import Path

    records = json.loads((Path(__file__).parents[2] / "benchmarks/data/owl-ldgba-sizes.json").read_text())
    for record in records[:574]:
        if len(record["formula"]) <= 40:
            LDGBA.from_ltl(record["formula"])
    formula = "G(Ga | (Fb & G(b | c)))"
    aut = LDGBA.from_ltl(formula)
    assert aut.num_states - (aut.sink is not None) == 4
    check(formula, aut)
