"""Shared checks for automata tests: language equivalence with Spot, LDGBA structure, good-for-MDPs."""

from __future__ import annotations

import numpy as np
import pytest
import spot

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.automata._gfm import gfm_certificate
from torchrl_ltl.automata._hoa import folded_twa


def check_structure(aut: LDGBA) -> None:
    """The paper's LDGBA definition, plus what translation promises: trimmed, one sink, all states reachable."""
    t = aut.to_tensors()
    delta, marks, eps, det = t.delta.numpy(), t.marks.numpy(), t.eps.numpy(), t.deterministic.numpy()
    assert delta.shape == marks.shape == (aut.num_states, 2 ** len(aut.aps))
    assert aut.num_sets >= 1
    assert det[delta[det]].all(), "deterministic part not closed"
    for q in range(aut.num_states):
        for d in eps[q][eps[q] >= 0]:
            assert not det[q] and det[d], f"ε-jump {q} -> {d} not from the initial into the deterministic part"
    assert (marks[~det] == 0).all(), "marks on initial-part transitions"
    if aut.num_eps == 0:
        assert det.all()
    # Dead states collapse into the one sink: nothing else is rejecting.
    expected = np.zeros(aut.num_states, bool)
    if aut.sink is not None:
        expected[aut.sink] = True
        assert (delta[aut.sink] == aut.sink).all() and (marks[aut.sink] == 0).all()
    assert (aut.rejecting == expected).all(), f"rejecting states {np.flatnonzero(aut.rejecting)} besides the sink"
    reach = {aut.initial}
    todo = [aut.initial]
    while todo:
        q = todo.pop()
        for d in set(delta[q].tolist()) | set(eps[q][eps[q] >= 0].tolist()):
            if d not in reach:
                reach.add(d)
                todo.append(d)
    assert len(reach) == aut.num_states, "unreachable states"


def good_for_mdps(aut: LDGBA) -> bool:
    """The certificate of ``_gfm``: every delayed jump is dominated (simulation, else Spot language inclusion)."""
    t = aut.to_tensors()
    delta, marks, det = t.delta.numpy(), t.marks.numpy(), t.deterministic.numpy()
    eps = [row[row >= 0].tolist() for row in t.eps.numpy()]
    cache: dict[int, spot.twa_graph] = {}

    def from_state(q: int) -> spot.twa_graph:
        if q not in cache:
            cache[q] = folded_twa(aut.aps, delta, marks, t.eps.numpy(), q, aut.num_sets)
        return cache[q]

    def includes(d: int, e: int) -> bool:
        return spot.contains(from_state(e), from_state(d))

    return gfm_certificate(delta, marks, eps, det, aut.initial, aut.sink, includes=includes)


def check_translation(formula: str, aut: LDGBA) -> None:
    assert spot.are_equivalent(aut.to_spot(), spot.formula(formula)), f"language differs for {formula}"
    check_structure(aut)
    assert good_for_mdps(aut), f"delayed jumps lose for {formula}"


def spot_accepts(formula_aut: spot.twa_graph, aps, prefix, cycle) -> bool:
    def letter(bits: int) -> str:
        return " & ".join(p if bits >> i & 1 else f"!{p}" for i, p in enumerate(aps)) or "1"

    text = "; ".join([letter(x) for x in prefix] + ["cycle{" + "; ".join(letter(x) for x in cycle) + "}"])
    word = spot.parse_word(text, formula_aut.get_dict())
    return formula_aut.intersects(word.as_automaton())


@pytest.fixture(name="spot_accepts")
def spot_accepts_fixture():
    """``spot_accepts(formula_aut, aps, prefix, cycle)``: whether Spot's automaton accepts the lasso."""
    return spot_accepts


@pytest.fixture
def check():
    return check_translation


@pytest.fixture
def structure():
    return check_structure


@pytest.fixture
def gfm():
    return good_for_mdps
