"""The exact belief filter against brute-force enumeration of every state sequence on a tiny PL-POMDP."""

from __future__ import annotations

import itertools

import pytest
import torch

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import PLPOMDP
from torchrl_ltl.errors import ConfigError, ProbabilityError
from torchrl_ltl.evaluation import BeliefFilter


def tiny_world(seed: int = 0) -> PLPOMDP:
    """3 states, 2 actions, 2 action-dependent observations, random labels over (a, b)."""
    gen = torch.Generator().manual_seed(seed)
    T = torch.rand(3, 2, 3, generator=gen, dtype=torch.float64) + 0.05
    obs = torch.rand(3, 2, 2, generator=gen, dtype=torch.float64) + 0.05
    labels = torch.rand(3, 4, generator=gen, dtype=torch.float64) + 0.05
    return PLPOMDP(
        T / T.sum(-1, keepdim=True),
        obs / obs.sum(-1, keepdim=True),
        labels / labels.sum(-1, keepdim=True),
        [0.5, 0.3, 0.2],
        aps=("a", "b"),
    )


def fg_a_or_gf_b() -> LDGBA:
    """FG a | GF b: from q0 jump to q1 (stay in a) or q2 (visit b forever); q3 is the sink."""
    return LDGBA(
        ["a", "b"],
        [[0] * 4, [3, 1, 3, 1], [2] * 4, [3] * 4],
        [[0] * 4, [0, 1, 0, 1], [0, 0, 1, 1], [0] * 4],
        eps=[[1, 2], [], [], []],
    )


def sample_percepts(belief: BeliefFilter, actions: list[int], gen: torch.Generator):
    """One episode drawn from the model's tables: the observations and automaton states the agent sees."""
    model, t = belief.model, belief.tables
    values, probs = model.label_distribution()

    def draw(p):
        return int(torch.multinomial(p, 1, generator=gen))

    s = draw(model.initial)
    o = [draw(model.reset_observations()[s])]
    z = [int(t.initial[values[s, draw(probs[s])]])]
    for a in actions:
        if a >= model.num_actions:  # ε-jump: the world is held
            o.append(o[-1])
            z.append(int(belief.eps[z[-1], a - model.num_actions]))
            continue
        s = draw(model.transitions[s, a])
        o.append(draw(model.observations[s, a]))
        z.append(int(t.next[z[-1], values[s, draw(probs[s])]]))
    return o, z


def brute_force_posterior(belief: BeliefFilter, actions: list[int], o: list[int], z: list[int]):
    """``P(s_t | percepts)`` and ``P(percepts)`` by summing over every world-state sequence."""
    model, t = belief.model, belief.tables
    values, probs = model.label_distribution()
    S, A = model.num_states, model.num_actions

    def z_prob(z_from, s, z_to, first=False):  # the labels of s that move the automaton from z_from to z_to
        total = 0.0
        for k in range(values.shape[1]):
            target = t.initial[values[s, k]] if first else t.next[z_from, values[s, k]]
            total += float(probs[s, k]) * (int(target) == z_to)
        return total

    posterior = torch.zeros(S, dtype=torch.float64)
    for seq in itertools.product(range(S), repeat=len(actions) + 1):
        w = float(model.initial[seq[0]]) * float(model.reset_observations()[seq[0], o[0]])
        w *= z_prob(None, seq[0], z[0], first=True)
        for k, a in enumerate(actions, start=1):
            if a >= A:
                ok = seq[k] == seq[k - 1] and int(belief.eps[z[k - 1], a - A]) == z[k]
                w *= float(ok)
            else:
                w *= float(model.transitions[seq[k - 1], a, seq[k]]) * float(model.observations[seq[k], a, o[k]])
                w *= z_prob(z[k - 1], seq[k], z[k])
        posterior[seq[-1]] += w
    return posterior / posterior.sum(), float(posterior.sum())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_filter_matches_enumeration(seed):
    belief = BeliefFilter(tiny_world(seed), fg_a_or_gf_b())
    gen = torch.Generator().manual_seed(seed)
    # Three episodes at once; the second takes an ε-jump at its second step (q0 loops on every label, so the
    # automaton is still in q0 there and has both jumps).
    episodes = []
    for i in range(3):
        actions = torch.randint(2, (4,), generator=gen).tolist()
        if i == 1:
            actions[1] = 2 + int(torch.randint(2, (), generator=gen))
        o, z = sample_percepts(belief, actions, gen)
        episodes.append((actions, o, z))
    assert episodes[1][2][2] in (1, 2)  # the jump happened
    acts = torch.tensor([e[0] for e in episodes])
    obs = torch.tensor([e[1] for e in episodes])
    zs = torch.tensor([e[2] for e in episodes])
    b = belief.reset(obs[:, 0], zs[:, 0])
    prob_init, b0, o0, z0 = belief.initial_beliefs()
    evidence = torch.stack([prob_init[(o0 == obs[i, 0]) & (z0 == zs[i, 0])].sum() for i in range(3)])
    for k in range(acts.shape[1]):
        b, likelihood = belief.update(b, zs[:, k], acts[:, k], obs[:, k + 1], zs[:, k + 1])
        evidence = evidence * likelihood
        for i, (actions, o, z) in enumerate(episodes):
            exact, total = brute_force_posterior(belief, actions[: k + 1], o[: k + 2], z[: k + 2])
            torch.testing.assert_close(b[i], exact, rtol=1e-10, atol=1e-12)
            assert float(evidence[i]) == pytest.approx(total, rel=1e-10)


def test_automaton_state_reveals_the_label():
    # One observation for all cells: only z0 (whether the first label was `a`) tells the cells apart.
    T = torch.eye(3, dtype=torch.float64)[:, None, :]
    world = PLPOMDP(T, torch.ones(3, 1), {1: {("a",): 0.5, (): 0.5}, 2: {("a",): 1.0}}, [0.2, 0.4, 0.4], aps=("a",))
    belief = BeliefFilter(world, "F a")
    prob, b, _, z = belief.initial_beliefs()
    a_seen = int(belief.tables.initial[1])
    torch.testing.assert_close(b[z == a_seen][0], torch.tensor([0.0, 1 / 3, 2 / 3], dtype=torch.float64))
    torch.testing.assert_close(b[z != a_seen][0], torch.tensor([0.5, 0.5, 0.0], dtype=torch.float64))
    assert prob.sum().item() == pytest.approx(1.0)


def test_product_belief_puts_the_mass_on_the_known_z():
    belief = BeliefFilter(tiny_world(), fg_a_or_gf_b())
    b = torch.tensor([[0.2, 0.3, 0.5], [1.0, 0.0, 0.0]], dtype=torch.float64)
    full = belief.product_belief(b, torch.tensor([0, 2]))
    assert full.shape == (2, 3, belief.num_z)
    torch.testing.assert_close(full[:, :, [0, 2]].sum(-1), b)
    assert full[0, :, 0].tolist() == b[0].tolist() and full[1, :, 2].tolist() == b[1].tolist()


def test_impossible_percept_is_an_error():
    T = torch.eye(2, dtype=torch.float64)[:, None, :]
    world = PLPOMDP(T, torch.eye(2), {}, [1.0, 0.0], aps=("a",))
    belief = BeliefFilter(world, "F a")
    with pytest.raises(ProbabilityError, match="probability 0"):
        belief.reset(torch.tensor([1]), torch.tensor([int(belief.tables.initial[0])]))


def test_too_large_product_is_refused():
    with pytest.raises(ConfigError, match=r"S × Z = 3 × \d+ = \d+ states"):
        BeliefFilter(tiny_world(), fg_a_or_gf_b(), max_product_states=5)
    with pytest.raises(ConfigError, match="must be a PLPOMDP"):
        BeliefFilter(object(), "F a")
