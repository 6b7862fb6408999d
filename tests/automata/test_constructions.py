"""Each construction on its own (not only the one that wins): language, structure, good for MDPs."""

from __future__ import annotations

import pytest
import spot

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.automata._semidet import (
    from_breakpoint,
    from_deterministic,
    from_deterministic_emerson_lei,
    from_semi_deterministic,
    from_semi_deterministic_jumps,
)
from torchrl_ltl.automata._spot import formula_aps, read_twa
from torchrl_ltl.automata._tables import TooLarge, reduce_tables

FORMULAS = list(dict.fromkeys(str(f) for f in spot.randltl(["a", "b", "c"], 160, seed=11, tree_size=(8, 20))))

# Formulas whose Spot automata are not semi-deterministic, so that the breakpoint construction is needed.
NOT_SEMI_DETERMINISTIC = [
    "G((a & F b) | (c & F d))",
    "G(a | F b | X F c)",
    "G((a & X X b) | (b & X X c))",
    "G(a | F(b & G c))",
    "(GF a & FG b) | GF(c & X b)",
    "G(F a | G b) & GF c",
    "GF(a R XXb)",
    "G(a | F(b & G c)) & GF d",
    "G(a -> (b U (c & F d)))",
    "GF(a & X(b R c))",
]


def build(construction, twa, formula: str) -> LDGBA | None:
    aut = read_twa(twa, formula_aps(spot.formula(formula)))
    try:
        tables = construction(aut, limit=3000)
    except TooLarge:
        return None
    if tables is None:
        return None
    return LDGBA._from_class_tables(reduce_tables(tables, mark_all=twa.acc().is_t()), formula)


def check_all(formula: str, check, structure, gfm) -> set[str]:
    """Apply every construction that fits; returns the names of those that did."""
    f = spot.formula(formula)
    tgba = spot.translate(f, "GeneralizedBuchi", "small")
    dela = spot.translate(f, "generic", "deterministic")
    parity = spot.translate(f, "parity", "deterministic")
    det_tgba = spot.translate(f, "GeneralizedBuchi", "deterministic")
    used = set()
    attempts = [
        ("deterministic", from_deterministic, det_tgba, spot.is_deterministic(det_tgba)),
        ("emerson-lei", from_deterministic_emerson_lei, dela, True),
        ("emerson-lei", from_deterministic_emerson_lei, parity, True),
        ("subset", from_semi_deterministic, tgba, spot.is_semi_deterministic(tgba)),
        ("breakpoint", from_breakpoint, tgba, True),
    ]
    for name, construction, twa, fits in attempts:
        if not fits or (name == "deterministic" and not twa.acc().is_generalized_buchi() and not twa.acc().is_t()):
            continue
        aut = build(construction, twa, formula)
        if aut is not None:
            check(formula, aut)
            used.add(name)
    if spot.is_semi_deterministic(tgba) and not spot.is_deterministic(tgba):
        aut = build(from_semi_deterministic_jumps, tgba, formula)
        if aut is not None:  # kept by translation only when certified; the language is right regardless
            assert spot.are_equivalent(aut.to_spot(), f)
            structure(aut)
            used.add("jumps" if gfm(aut) else "jumps (not certified)")
    return used


@pytest.mark.parametrize("formula", NOT_SEMI_DETERMINISTIC)
def test_breakpoint_on_non_semi_deterministic(formula, check, structure, gfm):
    assert not spot.is_semi_deterministic(spot.translate(formula, "GeneralizedBuchi", "small"))
    assert "breakpoint" in check_all(formula, check, structure, gfm)


@pytest.mark.parametrize("chunk", range(4))
def test_every_construction_on_random_formulas(chunk, check, structure, gfm):
    seen = set()
    for formula in FORMULAS[chunk::4]:
        seen |= check_all(formula, check, structure, gfm)
    assert {"deterministic", "emerson-lei", "subset", "breakpoint"} <= seen


def test_emerson_lei_simple_components_join_the_deterministic_part(structure):
    import spot

    from torchrl_ltl.automata._semidet import from_deterministic_emerson_lei
    from torchrl_ltl.automata._spot import read_twa
    from torchrl_ltl.automata._tables import reduce_tables

    # Spot's deterministic (Rabin) automaton of this formula has a component where only ``Inf`` can hold
    # (after ``a``: ``GF b``): its state is deterministic as it is, not an initial-part state plus a copy.
    formula = "(a & GFb) | (!a & FGc)"
    twa = spot.translate(formula, "generic", "deterministic")
    assert spot.is_deterministic(twa) and not twa.acc().is_generalized_buchi()
    tables = reduce_tables(from_deterministic_emerson_lei(read_twa(twa, ("a", "b", "c"))))
    assert tables.det[tables.delta[tables.initial]].any()  # the first letter a leads straight into it
    assert not tables.eps[tables.initial] and sum(map(len, tables.eps)) == 1  # one jump: into the FG c copy
    aut = LDGBA._from_class_tables(tables, formula=formula)
    structure(aut)
    assert spot.are_equivalent(aut.to_spot(), spot.formula(formula))
