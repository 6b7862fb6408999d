"""The master-theorem construction and the ε-jump reductions: language, structure, good for MDPs."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest
import spot

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.automata._jumps import absorb_into_jump_targets, add_covered_jumps, drop_dominated_jumps
from torchrl_ltl.automata._master import MAX_DEPTH, _depth, from_master_theorem
from torchrl_ltl.automata._semidet import from_breakpoint, from_semi_deterministic, from_semi_deterministic_jumps
from torchrl_ltl.automata._spot import formula_aps, read_twa
from torchrl_ltl.automata._tables import TooLarge, merge_letter_classes, reduce_tables

CORPUS = Path(__file__).parents[2] / "benchmarks" / "data" / "owl-ldgba-sizes.json"

# Products of trackers in Spot's automata, one state per guess here; and U/W/R/M under G, where only the
# weak/strong forms of the guessed subformulas give the right language.
MASTER = [
    "G((a & F b) | (c & F d))",
    "G((a & F b) | (b & F a) | (c & F d))",
    "GF(a & X X b) & GF(c & X X d)",
    "GF((a R X X b) & (c R X X d))",
    "F(a & G(b | F c | (F d & G e)))",
    "G(a | F(b & G c & (F d | G e)))",
    "G(a | (b U c))",
    "G(F a | (b M c))",
    "G(F a | (b W c))",
    "G(!a | (a U b))",
    "G !a | ((!a U b) W a)",
    "F a & G(!a | (b M c))",
    "(G(F(a & b) | (G a & X G c)) & G(F(d & e) | (G d & X G f)))",
    "FG(a | (b M !a))",
    "(FG a | GF b) & (FG c | GF a)",
]
RANDOM = list(dict.fromkeys(str(f) for f in spot.randltl(["a", "b", "c"], 120, seed=23, tree_size=(8, 20))))


def check_large(formula: str, aut: LDGBA, structure, gfm, spot_accepts) -> None:
    """Like the ``check`` fixture, but where Spot's equivalence test would complement a large nondeterministic
    automaton (minutes) the inclusion ``L(aut) ⊆ L(formula)`` is decided and the converse sampled on lassos."""
    f = spot.formula(formula)
    ours = aut.to_spot()
    if aut.num_states <= 10 and aut.num_sets <= 2:
        assert spot.are_equivalent(ours, f), f"language differs for {formula}"
    else:
        assert not ours.intersects(spot.translate(spot.formula.Not(f))), f"accepts a word outside {formula}"
        reference = spot.translate(f)
        rng = random.Random(5)
        n = 2 ** len(aut.aps)
        for _ in range(300):
            prefix = [rng.randrange(n) for _ in range(rng.randrange(5))]
            cycle = [rng.randrange(n) for _ in range(1 + rng.randrange(4))]
            expected = spot_accepts(reference, aut.aps, prefix, cycle)
            assert aut.accepts(prefix, cycle) == expected, (formula, prefix, cycle)
    structure(aut)
    assert gfm(aut), f"delayed jumps lose for {formula}"


@pytest.fixture
def check_any(structure, gfm, spot_accepts):
    return lambda formula, aut: check_large(formula, aut, structure, gfm, spot_accepts)


def master(formula: str) -> LDGBA | None:
    f = spot.formula(formula)
    try:
        tables = from_master_theorem(f, tuple(formula_aps(f)), limit=3000)
    except TooLarge:
        return None
    if tables is None:
        return None
    return LDGBA._from_class_tables(merge_letter_classes(reduce_tables(tables)), formula)


@pytest.mark.parametrize("formula", MASTER)
def test_master_theorem_on_chosen_formulas(formula, check_any):
    aut = master(formula)
    assert aut is not None
    check_any(formula, aut)


@pytest.mark.parametrize("chunk", range(3))
def test_master_theorem_on_random_formulas(chunk, check_any):
    built = 0
    for formula in RANDOM[chunk::3]:
        aut = master(formula)
        if aut is not None:
            check_any(formula, aut)
            built += 1
    assert built >= 30


def test_master_theorem_gives_up_on_too_many_guesses():
    f = spot.formula(" & ".join(f"GF p{i}" for i in range(9)))
    assert from_master_theorem(f, tuple(formula_aps(f))) is None


def test_master_theorem_beats_the_tracker_product():
    # Spot's automata need a product of three trackers (over 500 states after breakpoints); Owl: 72.
    aut = LDGBA.from_ltl("G((a & F b) | (c & F d) | (e & F f))")
    assert aut.num_states - (aut.sink is not None) <= 72


def reduced(construction, formula: str) -> LDGBA | None:
    twa = spot.translate(formula, "GeneralizedBuchi", "deterministic")
    aut = read_twa(twa, formula_aps(spot.formula(formula)))
    try:
        tables = construction(aut, limit=2000)
    except TooLarge:
        return None
    if tables is None or not any(tables.eps):
        return None
    tables = reduce_tables(tables)
    tables = reduce_tables(drop_dominated_jumps(reduce_tables(add_covered_jumps(drop_dominated_jumps(tables)))))
    tables = reduce_tables(absorb_into_jump_targets(tables))
    return LDGBA._from_class_tables(tables, formula)


@pytest.mark.parametrize("construction", [from_semi_deterministic, from_semi_deterministic_jumps, from_breakpoint])
def test_jump_reductions_keep_language_and_goodness(construction, check_any, structure):
    done = 0
    for formula in RANDOM[::2] + MASTER:
        aut = reduced(construction, formula)
        if aut is None:
            continue
        if construction is from_semi_deterministic_jumps:  # kept by translation only when certified
            assert spot.are_equivalent(aut.to_spot(), spot.formula(formula))
            structure(aut)
        else:
            check_any(formula, aut)
        done += 1
    assert done >= 5


def test_covered_jumps_merge_initial_states():
    # F a | FG b: the state before and after reading b differ only by the jump into G b; with the jump
    # added to the first (L(G b) ⊆ L(F a | FG b)) both merge. Owl: 3 states.
    aut = LDGBA.from_ltl("F a | FG b")
    assert aut.num_states - (aut.sink is not None) == 3


def test_initial_states_absorbed_into_equivalent_jump_targets():
    # FG a | F(a & X b): after a then b everything is accepted; the initial-part state that only waits to
    # jump into the universal state becomes that state. Owl: 4 states.
    aut = LDGBA.from_ltl("FG a | F(a & X b)")
    assert aut.num_states - (aut.sink is not None) == 4


def corpus_sample() -> list[str]:
    """Every 6th formula of Owl's corpus (translated in-process) and those the master construction wins."""
    formulas = [r["formula"] for r in json.loads(CORPUS.read_text())]
    short = [f for f in formulas if spot.length(spot.formula(f)) <= 40]
    return list(dict.fromkeys(short[::6] + [f for f in MASTER if f in formulas]))


SAMPLE = corpus_sample()


@pytest.mark.parametrize("chunk", range(4))
def test_owl_corpus_sample(chunk, check_any):
    for formula in SAMPLE[chunk::4]:
        check_any(formula, LDGBA.from_ltl(formula))


def test_formulas_nested_too_deep_are_left_to_the_other_constructions():
    # The construction recurses over the formula: a 5,000-deep X chain would exhaust Python's stack.
    assert _depth(spot.formula("G(a & F b)")) == 4
    deep = spot.formula("X" * (MAX_DEPTH + 1) + " a")
    assert _depth(deep) == MAX_DEPTH + 2 and from_master_theorem(deep, ("a",)) is None
    assert from_master_theorem(spot.formula("X" * (MAX_DEPTH - 2) + " a"), ("a",)) is not None
