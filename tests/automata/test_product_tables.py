"""Automaton tables per reward mode, and label projection by proposition name."""

from __future__ import annotations

import pytest
import torch

from torchrl_ltl.automata import LDGBA, LabelProjection, product_tables
from torchrl_ltl.errors import ConfigError, UnknownPropositionError


def test_accepting_and_redesign():
    # GF a as one state with an accepting self-loop, plus a q1 reached on b that pays when leaving.
    aut = LDGBA(["a", "b"], [[0, 0, 1, 1], [0, 0, 1, 1]], [[0, 1, 0, 1], [1, 1, 0, 0]])
    acc = product_tables(aut, reward=2.0, reward_mode="accepting")
    red = product_tables(aut, reward=2.0, reward_mode="redesign")
    assert acc.reward.tolist() == [[0, 2, 0, 2], [2, 2, 0, 0]]
    assert red.reward.tolist() == [[0, 0, 0, 2], [2, 2, 0, 0]]  # q0 -a-> q0 does not change q
    assert acc.num_visited == 1 and torch.equal(acc.next, aut.to_tensors().delta)
    assert acc.initial.tolist() == [0, 0, 1, 1]


def test_frontier_round_resets_when_all_sets_seen():
    aut = LDGBA(["a", "b"], [[0, 0, 0, 0]], [[0, 1, 2, 3]], num_sets=2)
    t = product_tables(aut, reward=1.0, reward_mode="frontier")
    a, b, ab = 0b01, 0b10, 0b11
    z = t.initial[0]
    pays = []
    for label in [a, a, b, b, a, ab, ab, b]:
        pays.append(t.reward[z, label].item())
        z = t.next[z, label]
    # b closes the round, which restarts with b counted: b again does not pay, a does; {a, b} is in every
    # set, so it pays each time and restarts from scratch.
    assert pays == [1, 0, 1, 0, 1, 1, 1, 1]
    assert t.visited_of(t.next[t.initial[0], a]).item() == 1 and t.q_of(z).item() == 0


def test_z_of_inverts_q_of_and_visited_of():
    aut = LDGBA(["a", "b"], [[0, 1, 1, 0], [1, 0, 0, 1]], [[0, 1, 2, 3], [0, 1, 2, 3]], num_sets=2)
    t = product_tables(aut, reward=1.0, reward_mode="frontier")
    z = torch.arange(t.num_states)
    assert torch.equal(t.z_of(t.q_of(z), t.visited_of(z)), z)
    with pytest.raises(ConfigError, match="num_visited=4"):
        t.z_of(t.q_of(z), None)


def test_frontier_keeps_visited_across_eps_and_marks_sink():
    # q0 (initial part) jumps into q1, where a and b are the two sets; c leads to the sink q2.
    delta = [[0] * 8, [1, 1, 1, 1, 2, 2, 2, 2], [2] * 8]
    marks = [[0] * 8, [0, 1, 2, 3, 0, 0, 0, 0], [0] * 8]
    aut = LDGBA(["a", "b", "c"], delta, marks, eps=[[1], [], []], num_sets=2)
    t = product_tables(aut)
    assert t.num_visited == 4 and t.eps.shape == (12, 1)
    assert t.eps[:4, 0].tolist() == [4, 5, 6, 7] and (t.eps[4:] == -1).all()
    assert t.sink.tolist() == [False] * 8 + [True] * 4


def test_frontier_with_one_set_is_accepting():
    aut = LDGBA(["a"], [[0, 0]], [[0, 1]])
    frontier, accepting = product_tables(aut), product_tables(aut, reward_mode="accepting")
    assert frontier.num_visited == 1
    assert torch.equal(frontier.reward, accepting.reward) and torch.equal(frontier.next, accepting.next)


def test_bad_mode():
    aut = LDGBA(["a"], [[0, 0]], [[0, 1]])
    with pytest.raises(ConfigError, match="'sparse'"):
        product_tables(aut, reward_mode="sparse")


def test_label_projection():
    proj = LabelProjection(["x", "b", "a"], ["a", "b"])
    assert proj(torch.tensor([[0, 1], [2, 7]])).tolist() == [[0, 0], [2, 3]]
    assert LabelProjection(["a", "b"], ["a", "b"]).identity
    with pytest.raises(UnknownPropositionError, match=r"\['c'\]"):
        LabelProjection(["a", "b"], ["a", "c"])
