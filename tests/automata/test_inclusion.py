"""Language inclusion between deterministic states: exact (against Spot), and what it makes smaller."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import spot
from spot import buddy

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.automata._gfm import direct_simulation_tables
from torchrl_ltl.automata._inclusion import language_inclusion_tables

OWL = Path(__file__).parents[2] / "benchmarks" / "data" / "owl-ldgba-sizes.json"

# Formulas of Owl's corpus where direct simulation could not show the inclusions that the ε-jump reductions
# need (``GF(a & X b)`` started before and after an ``a``), and that were larger than Owl's automata.
FORMERLY_LARGER = [
    "(GF(a & Xb) & GF(c & Xd) & GF(e & Xf))",
    "(FGa | GF(b & Xc))",
    "(GF(a & Xb) & GF(c & XXa))",
    "(GF(a & XXb) & GF(c & XXd))",
    "(GF(a & XXb) & GF(c & XXd) & GF(e & XXf))",
    "((GFa & FG(b | XXc)) | (FGc & GF(d & X(b | Xa))))",
]


def _twa(delta: np.ndarray, marks: np.ndarray, num_sets: int, initial: int, bdict) -> spot.twa_graph:
    """The tables as a Spot automaton over two propositions (class ``c`` is the letter with bits ``c``)."""
    aut = spot.make_twa_graph(bdict)
    props = [buddy.bdd_ithvar(aut.register_ap(p)) for p in ("p", "q")]
    aut.set_generalized_buchi(num_sets)
    aut.new_states(delta.shape[0])
    aut.set_init_state(initial)
    for q in range(delta.shape[0]):
        for c in range(delta.shape[1]):
            cond = buddy.bddtrue
            for i, v in enumerate(props):
                cond &= v if c >> i & 1 else buddy.bdd_not(v)
            aut.new_edge(q, int(delta[q, c]), cond, [s for s in range(num_sets) if marks[q, c] >> s & 1])
    return aut


def test_inclusion_agrees_with_spot_on_random_automata():
    rng = np.random.default_rng(3)
    bdict = spot.make_bdd_dict()
    pairs = included = 0
    for _ in range(60):
        n, num_sets = int(rng.integers(1, 6)), int(rng.integers(1, 4))
        delta = rng.integers(0, n, (n, 4))
        marks = rng.integers(0, 1 << num_sets, (n, 4)) * (rng.random((n, 4)) < 0.6)
        incl = language_inclusion_tables(delta, marks, num_sets)
        sim = direct_simulation_tables(delta, marks, np.ones(n, bool), None)
        assert not (sim & ~incl).any(), "simulation shows an inclusion that does not hold"
        auts = [_twa(delta, marks, num_sets, q, bdict) for q in range(n)]
        for d in range(n):
            for e in range(n):
                assert incl[d, e] == spot.contains(auts[e], auts[d]), (delta.tolist(), marks.tolist(), d, e)
                pairs += 1
                included += bool(incl[d, e])
    assert pairs > 300 and 0.2 < included / pairs < 0.9  # both answers occur


def test_inclusion_beyond_simulation():
    # GF b over classes (b, !b): state 0 marks its b-edges, states 1 and 2 mark the edge after a b.
    delta = np.array([[0, 0], [2, 1], [2, 1]])
    marks = np.array([[1, 0], [0, 0], [1, 1]])
    assert language_inclusion_tables(delta, marks, 1).all()
    assert not direct_simulation_tables(delta, marks, np.ones(3, bool), None).all()


@pytest.mark.parametrize("formula", FORMERLY_LARGER)
def test_formerly_larger_formulas_are_at_most_owls_size(formula, check):
    owl = {r["formula"]: r["properties"]["size"] for r in json.loads(OWL.read_text())}
    aut = LDGBA.from_ltl(formula)
    assert aut.num_states - (aut.sink is not None) <= owl[formula]
    check(formula, aut)
