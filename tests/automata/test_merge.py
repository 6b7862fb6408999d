"""Merging language-equivalent deterministic-part states: smaller where bisimulation cannot merge, same language."""

from __future__ import annotations

import numpy as np
import pytest
import spot

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.automata._merge import distinct_languages, merge_equivalent_states
from torchrl_ltl.automata._omega import Alphabet
from torchrl_ltl.automata._semidet import from_breakpoint, from_deterministic, from_semi_deterministic_jumps
from torchrl_ltl.automata._spot import formula_aps, read_twa
from torchrl_ltl.automata._tables import ClassTables, reduce_tables
from torchrl_ltl.automata._translate import _certified

# Owl's sizes for these (its corpus); Spot's deterministic automata keep states that track different
# pending obligations of one language (12, 11 and 49 states before merging).
SHRUNK = {
    "G(a | Gb | ((!b) U ((c | (!b & d & X((!b) U (e)))))))": 5,
    "G((Fa & Gb) | (((a) W (c)) & ((c) W (d))))": 6,
}

FORMULAS = [
    *SHRUNK,
    "G((a & XXb) | (b & XXc) | (c & XFd))",
    "GF(((a) R (XXb)) & ((c) R (XXd)))",
    "G(a | X!a | X(((a | X!a)) U ((!b & Xb))))",
    "GF(a & XXb) | FG(c | Xd)",
    "(GFa | FGb) & G(c | F(d & Xa))",
    "G(a | F(b & Xb))",
    "FG(a | ((b) M (!a)))",
]
# The formulas of Owl's corpus whose results the merging made smaller, with the sizes it reached.
CORPUS_SHRUNK = {
    "G((a & b) | (Fa & F!b & Fc))": 3,
    "G((a & Fb) | (c & Fd))": 5,
    "G((Fa & Gb) | (((a) W (c)) & ((c) W (d))))": 6,
    "G((a & Fb) | (b & Fa) | (c & Fd))": 11,
    "((((F!a & X!b) | (Ga & Xb))) R ((Fc & Xa)))": 15,
    "((((a) U (Xa))) W (((((Fa) W (a))) R (((b) U (c))))))": 12,
    "(Fa & G(Xb | (b & Fc)))": 10,
    "(GF!a & G(a | XFb))": 1,
    "(GFa & GF!a & G(a | XFb))": 1,
    "G((a & XXb) | (b & XXc) | (c & XFd))": 59,
    "(((!a) R (((!b) U (G!c)))) | ((((a & F!b) | (!a & Gb))) U (((b) R (F(!b & Fc))))))": 5,
    "FG((a & Fb) | ((Fc) U ((a & Fc))))": 3,
    "FG(((a) U (XXb)) | ((c) U (XXd)))": 36,
    "G(a | X!a | X(((a | X!a)) U ((!b & Xb))))": 6,
    "G(!a | ((a) U ((b & ((b) U ((c & ((c) U (d)))))))))": 9,
    "G(a | Gb | ((!b) U ((c | (!b & d & X((!b) U (e)))))))": 5,
    "G(a | G(b | XGc) | (((b | Fd | XG(c | d))) U ((d | e))))": 4,
    "G(a | G!b | (((c | X((b) R (!d)) | X((!b) U ((d & Fe))))) U (b)))": 8,
    (
        "G((((a & Xa) | (!a & X!a)) & ((b & Xb) | (!b & X!b)) & ((c & Xc) | (!c & X!c)) & ((d & Xd) | (!d & X"
        "!d))) | X(!e & (((((a & Xa) | (!a & X!a)) & ((b & Xb) | (!b & X!b)) & ((c & Xc) | (!c & X!c)) & ((d "
        "& Xd) | (!d & X!d)))) U (e))))"
    ): 33,
    "G(a | (((b | X((c) R (!d)) | X((!c) U ((d & Fe))))) U ((c | G(b | X((c) R (!d)) | X((!c) U ((d & Fe))))))))": 6,
    (
        "XX(G(!a | X(b & ((Fa) U (c))) | X(!b & ((G!a) R (!c)))) & G(a | X((b | ((Fa) U (c))) & (!b | ((G!a) "
        "R (!c))))))"
    ): 13,
    (
        "G(!a | Xa | X((!a) U ((!a & !b & X(!a & b & ((!a) U ((!a & !b & X(!a & b & ((!a) U ((!a & !b & X(!a "
        "& b)))))))))))))"
    ): 8,
}
RANDOM = list(dict.fromkeys(str(f) for f in spot.randltl(["a", "b", "c"], 150, seed=41, tree_size=(8, 22))))


def _tables(formula: str, options: tuple[str, ...]) -> ClassTables | None:
    f = spot.formula(formula)
    twa = spot.translate(f, *options)
    aut = read_twa(twa, formula_aps(f))
    if spot.is_deterministic(twa):
        return reduce_tables(from_deterministic(aut)) if aut.is_generalized_buchi else None
    tables = from_semi_deterministic_jumps(aut) or from_breakpoint(aut)
    return None if tables is None else reduce_tables(tables)


def _ldgba(tables: ClassTables, formula: str) -> LDGBA:
    return LDGBA._from_class_tables(tables, formula)


@pytest.mark.parametrize("formula, size", sorted(SHRUNK.items()))
def test_translation_reaches_owls_size(formula, size, check):
    aut = LDGBA.from_ltl(formula)
    assert aut.num_states - (aut.sink is not None) <= size
    check(formula, aut)


@pytest.mark.parametrize("formula, size", sorted(CORPUS_SHRUNK.items()))
def test_corpus_results_that_merging_shrinks(formula, size, check):
    aut = LDGBA.from_ltl(formula)
    assert aut.num_states - (aut.sink is not None) <= size
    check(formula, aut)


@pytest.mark.parametrize("formula", FORMULAS)
def test_merged_deterministic_automata_keep_their_language(formula, check):
    tables = _tables(formula, ("GeneralizedBuchi", "deterministic", "medium"))
    if tables is None:
        pytest.skip("Spot's automaton is neither deterministic generalized Büchi nor usable by a construction")
    merged = merge_equivalent_states(tables)
    assert merged.size() <= tables.size()
    if _certified(merged):
        check(formula, _ldgba(merged, formula))
    else:
        # Languages are kept whatever the certificate says; the translation would not use this one.
        assert spot.are_equivalent(_ldgba(merged, formula).to_spot(), spot.formula(formula))


@pytest.mark.parametrize("chunk", range(3))
def test_merging_random_formulas_keeps_language(chunk, structure):
    for formula in RANDOM[chunk::3]:
        tables = _tables(formula, ("GeneralizedBuchi", "deterministic", "medium"))
        if tables is None:
            continue
        merged = merge_equivalent_states(tables)
        aut = _ldgba(merged, formula)
        assert spot.are_equivalent(aut.to_spot(), spot.formula(formula)), formula
        structure(aut)


def test_unsound_merge_is_refused():
    # GF a over the classes (a, !a): state 1 is entered on a and marks both its edges, state 0 marks none.
    # Both accept GF a, but sending the a-edge of state 0 to itself would leave no marked edge at all.
    alphabet = Alphabet(("a",), np.array([1, 0]), np.array([1, 0]))
    delta = np.array([[1, 0], [1, 0]])
    marks = np.array([[0, 0], [1, 1]])
    tables = ClassTables(alphabet, delta, marks, [[], []], np.ones(2, bool), 0, 1)
    merged = merge_equivalent_states(tables)
    assert merged.num_states == 2
    assert spot.are_equivalent(_ldgba(merged, "GF a").to_spot(), spot.formula("GF a"))


def test_distinct_languages_bound_deterministic_results():
    # Merging keeps the languages and cannot go below their number; G(a | Gb | ...) ends one state above it
    # (Spot's SAT-based minimiser finds no deterministic Büchi automaton of 4 states: one language needs two
    # states to see its marks). Every state of Spot's automaton of GF(a & XXb) accepts GF(a & XXb).
    tables = _tables("G(a | Gb | ((!b) U ((c | (!b & d & X((!b) U (e)))))))", ("generic", "deterministic"))
    merged = merge_equivalent_states(tables)
    assert distinct_languages(tables) == distinct_languages(merged) == 4
    assert merged.size() == 5 < tables.size()
    recurrent = _tables("GF(a & XXb)", ("GeneralizedBuchi", "deterministic"))
    assert recurrent.size() > 1 and distinct_languages(recurrent) == 1
