"""LTL -> LDGBA: language equivalence with Spot, LDGBA structure, good for MDPs, acceptance of lassos."""

from __future__ import annotations

import itertools
import random

import pytest
import spot
import spot.gen as sg

from torchrl_ltl.automata import LDGBA

PAPER = [
    "(GF a | GF b) & G !c",  # grid Task 1
    "GF(a & F b) & G !c",  # grid Task 2
    "GF(Print & F(a | c)) & G !S",  # office Task 1
    "(!(a | c) U Print) & (!Sply U (a | c)) & F Sply & G !S",  # office Task 2
    "GF(a & F b)",  # warehouse team task
    "F b & G !B",  # go-to-goal
    "□◇(a ∧ ◇b) ∧ □¬c",  # Task 2 in UTF-8
]
DAC = [str(f) for f in sg.ltl_patterns(sg.LTL_DAC_PATTERNS)]


def random_formulas() -> list[str]:
    """550 distinct random formulas over 1 to 5 propositions (fixed seeds)."""
    out: dict[str, None] = {}
    for seed, num_aps in enumerate((1, 2, 3, 4, 5)):
        aps = ["a", "b", "c", "d", "e"][:num_aps]
        for f in spot.randltl(aps, 130, seed=seed, tree_size=(5, 22)):
            out.setdefault(str(f))
    formulas = list(out)
    assert len(formulas) >= 500
    return formulas[:550]


RANDOM = random_formulas()


@pytest.mark.parametrize("formula", PAPER + DAC)
def test_paper_and_dac_patterns(formula, check):
    check(formula, LDGBA.from_ltl(formula))


@pytest.mark.parametrize("chunk", range(10))
def test_random_formulas(chunk, check):
    for formula in RANDOM[chunk::10]:
        check(formula, LDGBA.from_ltl(formula))


def test_task2_is_deterministic_with_sink():
    aut = LDGBA.from_ltl("GF(a & F b) & G !c")
    assert aut.num_eps == 0 and aut.deterministic.all()
    assert aut.sink is not None
    c = aut.aps.index("c")
    t = aut.to_tensors()
    assert (t.delta[:, 1 << c] == aut.sink).all()  # reading c anywhere is fatal


def test_fg_or_gf_has_jumps():
    aut = LDGBA.from_ltl("FG a | GF b")
    assert aut.num_eps >= 1
    assert not aut.deterministic[aut.initial]


def test_safety_marks_every_transition_off_the_sink():
    aut = LDGBA.from_ltl("G(a -> X b)")
    t = aut.to_tensors()
    off_sink = t.delta != aut.sink
    assert aut.num_sets == 1
    assert (t.marks[off_sink] == 1).all() and (t.marks[~off_sink] == 0).all()


def test_generalized_acceptance_is_kept():
    aut = LDGBA.from_ltl("GF a & GF b & GF c")
    assert aut.num_sets == 3 and aut.num_states == 1


def test_degeneralize(check):
    generalized = [
        "GF a & GF b & GF c",
        "G(a -> F b) & G(c -> F d)",
        "GF a & GF b & FG c",
        "(GF a & GF b) | FG c",
        "GF(a & X X b) & GF(c & X d)",
        "G(F a & F b) & (FG c | GF d)",
        "GF a & GF b & G(c -> X !c)",
    ]
    formulas = [f for f in generalized + PAPER + DAC + RANDOM if LDGBA.from_ltl(f).num_sets > 1]
    assert len(formulas) >= 15
    for formula in formulas:
        paper_style = LDGBA.from_ltl(formula).degeneralize()
        assert paper_style.num_sets == 1
        check(formula, paper_style)
    task2 = LDGBA.from_ltl("GF(a & F b) & G !c").degeneralize()
    t = task2.to_tensors()
    a, b, c = (1 << task2.aps.index(p) for p in "abc")
    # The paper's automaton up to which event comes first: q0 -x-> q1, q1 -y-> q0 accepting, c traps.
    x, y = (a, b) if t.delta[0, a] == 1 else (b, a)
    assert t.delta[0, x] == 1 and t.marks[0, x] == 0 and t.delta[0, y] == 0
    assert t.delta[1, y] == 0 and t.marks[1, y] == 1 and t.delta[1, x] == 1
    assert (t.delta[:, c] == task2.sink).all() and task2.num_states == 3


def test_extra_propositions_and_order():
    aut = LDGBA.from_ltl("F a", aps=["z", "a", "y"])
    assert aut.aps == ("z", "a", "y")
    assert aut.accepts([{"z"}, {"a"}], [set()])
    assert not aut.accepts([], [{"z", "y"}])


def test_trivial_formulas():
    true, false = LDGBA.from_ltl("true"), LDGBA.from_ltl("false")
    assert true.aps == () and true.accepts([], [0]) and true.sink is None
    assert false.num_states == 1 and false.sink == 0 and not false.accepts([], [0])


def test_accepts_agrees_with_spot_on_random_lassos(spot_accepts):
    rng = random.Random(7)
    formulas = PAPER[:6] + DAC[::3] + RANDOM[::25]
    checked = accepted = 0
    for formula in formulas:
        aut = LDGBA.from_ltl(formula)
        reference = spot.translate(formula)
        for _ in range(12):
            n = 2 ** len(aut.aps)
            prefix = [rng.randrange(n) for _ in range(rng.randrange(4))]
            cycle = [rng.randrange(n) for _ in range(1 + rng.randrange(3))]
            expected = spot_accepts(reference, aut.aps, prefix, cycle)
            assert aut.accepts(prefix, cycle) == expected, (formula, prefix, cycle)
            checked += 1
            accepted += expected
    # Both outcomes occur often enough for the comparison to mean something.
    assert checked > 400 and 0.15 < accepted / checked < 0.85


def test_translation_is_deterministic_across_calls():
    first = LDGBA.from_ltl("G((a & F b) | (c & F d))")
    second = LDGBA.from_ltl("G((a & F b) | (c & F d))")
    for x, y in itertools.zip_longest(first.to_tensors(), second.to_tensors()):
        assert (x == y).all()
