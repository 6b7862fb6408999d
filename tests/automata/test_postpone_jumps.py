"""Postponing ε-jumps past one-successor targets: fewer states, same language, still good for MDPs."""

from __future__ import annotations

import random

import numpy as np
import pytest
import spot

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.automata._jumps import postpone_jumps
from torchrl_ltl.automata._master import from_master_theorem
from torchrl_ltl.automata._omega import Alphabet
from torchrl_ltl.automata._semidet import from_breakpoint
from torchrl_ltl.automata._spot import formula_aps, read_twa
from torchrl_ltl.automata._tables import ClassTables, reduce_tables

# Owl's corpus: Owl 47 states; the master-theorem construction jumps into states that wait a letter or two.
WAITING = "GF(((a) R (XXb)) & ((c) R (XXd)))"
RANDOM = list(dict.fromkeys(str(f) for f in spot.randltl(["a", "b"], 300, seed=7, tree_size=(6, 18))))


def _ldgba(tables: ClassTables, formula: str) -> LDGBA:
    return LDGBA._from_class_tables(tables, formula)


def _jump_constructions(formula: str) -> list[ClassTables]:
    f = spot.formula(formula)
    aps = formula_aps(f)
    out = [from_master_theorem(f, aps, None)]
    twa = spot.translate(f, "GeneralizedBuchi", "deterministic", "medium")
    if not spot.is_deterministic(twa):
        out.append(from_breakpoint(read_twa(twa, aps)))
    return [reduce_tables(t) for t in out if t is not None and any(t.eps)]


def _check_waiting(aut: LDGBA, structure, gfm, spot_accepts) -> None:
    """The checks of ``check`` for :data:`WAITING`, whose full equivalence test is out of reach: Spot complements
    its LDGBA into 1.1 M states (minutes). Inclusion in the formula is exact; the converse is sampled on lassos."""
    structure(aut)
    assert gfm(aut), "delayed jumps lose"
    assert not aut.to_spot().intersects(spot.translate(spot.formula_Not(spot.formula(WAITING))))
    rng = random.Random(3)
    reference = spot.translate(WAITING)
    accepted = 0
    for _ in range(300):
        prefix = [rng.randrange(16) for _ in range(rng.randrange(4))]
        cycle = [rng.randrange(16) for _ in range(1 + rng.randrange(4))]
        expected = spot_accepts(reference, aut.aps, prefix, cycle)
        assert aut.accepts(prefix, cycle) == expected, (prefix, cycle)
        accepted += expected
    assert 30 < accepted < 270  # both outcomes are sampled often


def test_translation_is_below_owl_where_jump_targets_wait(structure, gfm, spot_accepts):
    aut = LDGBA.from_ltl(WAITING)
    assert aut.num_states - (aut.sink is not None) < 47
    _check_waiting(aut, structure, gfm, spot_accepts)


def test_postponing_shrinks_the_master_construction(structure, gfm, spot_accepts):
    (tables, *_) = _jump_constructions(WAITING)
    postponed = reduce_tables(postpone_jumps(tables))
    assert postponed.size() < tables.size()
    _check_waiting(_ldgba(postponed, WAITING), structure, gfm, spot_accepts)


def test_a_jump_is_postponed_along_a_chain_of_waiting_states():
    # FG a over the classes (a, !a): 0 loops on both and jumps to 1, which waits a letter into 2, which waits
    # into 3 (G a: 3 on a, the sink 4 on !a).
    alphabet = Alphabet(("a",), np.array([1, 0]), np.array([1, 0]))
    delta = np.array([[0, 0], [2, 2], [3, 3], [3, 4], [4, 4]])
    marks = np.array([[0, 0], [0, 0], [0, 0], [1, 0], [0, 0]])
    tables = ClassTables(alphabet, delta, marks, [[1], [], [], [], []], np.array([0, 1, 1, 1, 1], bool), 0, 1)
    postponed = postpone_jumps(tables)
    assert postponed.eps[0] == [3]
    assert reduce_tables(postponed).num_states == 3
    assert spot.are_equivalent(_ldgba(reduce_tables(postponed), "FG a").to_spot(), spot.formula("FG a"))


def test_a_jump_from_a_state_that_does_not_loop_stays():
    # 0 reads a to itself but !a to the sink: jumping one letter later would accept !a·G a, which 0 rejects.
    alphabet = Alphabet(("a",), np.array([1, 0]), np.array([1, 0]))
    delta = np.array([[0, 4], [2, 2], [3, 3], [3, 4], [4, 4]])
    marks = np.array([[0, 0], [0, 0], [0, 0], [1, 0], [0, 0]])
    tables = ClassTables(alphabet, delta, marks, [[1], [], [], [], []], np.array([0, 1, 1, 1, 1], bool), 0, 1)
    assert postpone_jumps(tables) is tables


def test_a_marked_waiting_state_is_not_skipped():
    # 1 marks the letter it waits on: skipping it would drop a mark (harmless for Büchi, but not shown here).
    alphabet = Alphabet(("a",), np.array([1, 0]), np.array([1, 0]))
    delta = np.array([[0, 0], [2, 2], [2, 3], [3, 3]])
    marks = np.array([[0, 0], [1, 1], [1, 0], [0, 0]])
    tables = ClassTables(alphabet, delta, marks, [[1], [], [], []], np.array([0, 1, 1, 1], bool), 0, 1)
    assert postpone_jumps(tables) is tables


@pytest.mark.parametrize("formula", ["GF(a R XXb)", "FG(XXa)", "FG(a R XXb)", "GF((a R XXb) & (b R XXa))"])
def test_postponing_keeps_language_and_goodness(formula, check):
    built = _jump_constructions(formula)
    postponed = [postpone_jumps(t) for t in built]
    assert any(p is not t for p, t in zip(postponed, built, strict=True)), "nothing to postpone"
    for tables in postponed:
        check(formula, _ldgba(reduce_tables(tables), formula))


def test_postponing_random_formulas_keeps_language_and_goodness(check):
    postponed_any = False
    for formula in RANDOM:
        for tables in _jump_constructions(formula):
            postponed = postpone_jumps(tables)
            if postponed is tables:
                continue
            postponed_any = True
            check(formula, _ldgba(reduce_tables(postponed), formula))
    assert postponed_any, "no random formula had a jump to postpone: the test checks nothing"
