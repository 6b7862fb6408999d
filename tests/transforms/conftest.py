"""Automata, worlds and env factories shared by the transform tests."""

from __future__ import annotations

import pytest
import torch

from torchrl_ltl.automata import LDGBA, authors_automaton
from torchrl_ltl.envs import PLPOMDP, PLPOMDPEnv


def fg_a_or_gf_b() -> LDGBA:
    """FG a | GF b over (a, b): q0 jumps to q1 (FG a: stay in a, else the dead state q3) or q2 (GF b)."""
    delta = [[0, 0, 0, 0], [3, 1, 3, 1], [2, 2, 2, 2], [3, 3, 3, 3]]
    marks = [[0, 0, 0, 0], [0, 1, 0, 1], [0, 0, 1, 1], [0, 0, 0, 0]]
    return LDGBA(["a", "b"], delta, marks, eps=[[1, 2], [], [], []])


def gf_a_gf_b() -> LDGBA:
    """GF a & GF b with two acceptance sets on one state."""
    return LDGBA(["a", "b"], [[0, 0, 0, 0]], [[0, 1, 2, 3]], num_sets=2)


def gf_a_then_b() -> LDGBA:
    """GF(a & F b) over (a, b): q0 waits for a, q1 waits for b; both moves accepting."""
    return LDGBA(["a", "b"], [[0, 1, 0, 1], [1, 1, 0, 0]], [[0, 1, 0, 1], [0, 0, 1, 1]])


def self_loop_task() -> LDGBA:
    """Over (a, b): q0 --b--> q0 is accepting (a self-loop), q0 --a--> q1 accepting, q1 --*--> q0 not."""
    return LDGBA(["a", "b"], [[0, 1, 0, 1], [0, 0, 0, 0]], [[0, 1, 1, 1], [0, 0, 0, 0]])


def label_world(aps=("a", "b"), initial: int = 0) -> PLPOMDP:
    """Action ``l`` moves to state ``l``, which emits label ``l`` and is observed exactly: scripted traces."""
    n = 2 ** len(aps)
    transitions = torch.zeros(n, n, n, dtype=torch.float64)
    transitions[:, torch.arange(n), torch.arange(n)] = 1.0
    start = torch.zeros(n, dtype=torch.float64)
    start[initial] = 1.0
    labels = (torch.arange(n)[:, None], torch.ones(n, 1, dtype=torch.float64))
    return PLPOMDP(transitions, torch.eye(n), labels, start, aps=aps)


@pytest.fixture
def automata():
    """Factories of the hand-built automata, by name."""
    return {
        "task2": lambda: authors_automaton("task2"),
        "fg_a_or_gf_b": fg_a_or_gf_b,
        "gf_a_gf_b": gf_a_gf_b,
        "gf_a_then_b": gf_a_then_b,
        "self_loop": self_loop_task,
    }


@pytest.fixture
def make_label_world():
    return label_world


@pytest.fixture
def world_env():
    """``world_env(num_envs=3, max_steps=6, aps=("a", "b"), initial=0)``: a seeded PLPOMDPEnv of the label world.

    A plain factory, so ``functools.partial(world_env, 2)`` can make the envs of SerialEnv / ParallelEnv.
    """

    def make(num_envs: int = 3, max_steps: int | None = 6, aps=("a", "b"), initial: int = 0) -> PLPOMDPEnv:
        return PLPOMDPEnv(label_world(aps, initial), num_envs=num_envs, max_steps=max_steps, seed=0)

    return make


@pytest.fixture
def eps_task():
    """The factory of FG a | GF b (ε-jumps from q0 to q1 and q2)."""
    return fg_a_or_gf_b
