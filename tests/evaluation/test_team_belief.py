"""The warehouse team's belief and QMDP yardstick: against brute-force enumeration, the env, the joint oracle."""

from __future__ import annotations

import math
from collections import defaultdict

import pytest
import torch
from torchrl.envs.utils import step_mdp

from torchrl_ltl.automata import product_tables
from torchrl_ltl.envs import Warehouse, make_warehouse_env, warehouse_automaton
from torchrl_ltl.errors import ConfigError, ProbabilityError, ShapeError
from torchrl_ltl.evaluation import JointOracle, TeamBelief, TeamBeliefPolicy, evaluate_agents

SMALL = "a . b\n0 . 1"
REWARD_MODE = "redesign"


def brute_force_filter(world: Warehouse):
    """The team's Bayes filter written out state by state from the documented rules, over dicts of states.

    States are ``(c0, c1, box0, box1, z0, z1)``. Returns ``reset(o0, o1, z0, z1)`` and
    ``update(belief, a0, a1, o0, o1, z0, z1)``, each giving a normalised dict.
    """
    model = world.model
    T, O, O_reset = model.transitions.tolist(), model.observations.tolist(), model.reset_observations().tolist()
    kind = {world.state(c): "a" for c in world.grid.cells_of("a")} | {
        world.state(c): "b" for c in world.grid.cells_of("b")
    }
    t = product_tables(warehouse_automaton(), reward=10.0, reward_mode=REWARD_MODE)
    nxt, initial = t.next.tolist(), t.initial.tolist()
    bit = {None: 0, "a": 1, "b": 2}

    def perceive(cell: int, box: int) -> tuple[str | None, int]:
        if box == 0 and kind.get(cell) == "a":
            return "a", 1
        if box == 1 and kind.get(cell) == "b":
            return "b", 2
        return None, box

    def normalised(belief: dict) -> dict:
        total = sum(belief.values())
        return {s: p / total for s, p in belief.items() if p > 0}

    def reset(o0, o1, z0, z1):
        c0, c1 = world.starts
        (l0, b0), (l1, b1) = perceive(c0, 0), perceive(c1, 0)
        state = (c0, c1, b0, b1, initial[bit[l0]], initial[bit[l1]])
        assert state[4:] == (z0, z1)
        return normalised({state: O_reset[c0][o0] * O_reset[c1][o1]})

    def update(belief, a0, a1, o0, o1, z0, z1):
        out = defaultdict(float)
        for (c0, c1, b0, b1, y0, y1), p in belief.items():
            for s0 in range(len(T)):
                for s1 in range(len(T)):
                    p_move = T[c0][a0][s0] * T[c1][a1][s1]
                    if p_move == 0:
                        continue
                    n0 = c0 if s0 == c1 else s0  # agent 0 first, agent 1 still in c1
                    n1 = c1 if s1 == n0 else s1  # then agent 1, agent 0 in its new cell
                    (l0, m0), (l1, m1) = perceive(n0, b0), perceive(n1, b1)
                    if m0 == m1 == 2:
                        m0 = m1 = 0
                    w0, w1 = nxt[y0][bit[l0]], nxt[y1][bit[l1]]
                    if (w0, w1) != (z0, z1):
                        continue
                    out[(n0, n1, m0, m1, w0, w1)] += p * p_move * O[n0][o0] * O[n1][o1]
        return normalised(out)

    return reset, update


def as_dict(oracle: JointOracle, belief: torch.Tensor) -> dict:
    """One row ``[P, C]`` of a team belief as ``{(c0, c1, box0, box1, z0, z1): prob}`` over its support."""
    pairs, columns = oracle.pairs.tolist(), oracle.columns.tolist()
    return {(*pairs[p], *columns[c]): belief[p, c].item() for p, c in belief.nonzero().tolist()}


def percepts(td):
    agents = td["agents"]
    return agents["observation_index"], agents["q"]


def true_state(oracle: JointOracle, td) -> tuple[torch.Tensor, torch.Tensor]:
    """Each row's true (pair, column), from the env's privileged cells and boxes and the automaton states."""
    cells, box, q = td["agents", "state"], td["agents", "box"], td["agents", "q"]
    pair = oracle.pair_id[cells[:, 0], cells[:, 1]]
    return pair, oracle.column_id[box[:, 0], box[:, 1], q[:, 0], q[:, 1]]


@pytest.fixture(scope="module")
def noisy_small():
    world = Warehouse(SMALL, move_success=0.8, observe_correct=0.6)
    return world, JointOracle(world, gamma=0.9, reward_mode=REWARD_MODE)


def test_update_matches_brute_force_enumeration(noisy_small):
    world, oracle = noisy_small
    team = TeamBelief(oracle)
    reset, update = brute_force_filter(world)
    num = 6
    env = make_warehouse_env(num, world=world, seed=3, reward_mode=REWARD_MODE)
    gen = torch.Generator().manual_seed(0)
    td = env.reset()
    obs, z = percepts(td)
    belief = team.reset(obs, z)
    reference = [reset(*obs[i].tolist(), *z[i].tolist()) for i in range(num)]
    compared = 0
    for _ in range(25):
        for i in range(num):
            got = as_dict(oracle, belief[i])
            assert got.keys() == reference[i].keys()
            assert max(abs(got[s] - p) for s, p in reference[i].items()) < 1e-10
            compared += 1
        action = torch.randint(0, 5, (num, 2), generator=gen)
        td = step_mdp(env.step(td.set(("agents", "action"), action)))
        obs, z = percepts(td)
        belief, likelihood = team.update(belief, action, obs, z)
        assert bool((likelihood > 0).all())
        reference = [update(reference[i], *action[i].tolist(), *obs[i].tolist(), *z[i].tolist()) for i in range(num)]
    assert compared == 25 * num
    # The noise spreads the beliefs: the comparison covered more than point masses.
    assert max(len(r) for r in reference) > 1


def test_belief_is_normalised_and_holds_the_true_state_on_the_paper_map():
    oracle = JointOracle(gamma=0.99, reward_mode=REWARD_MODE)
    policy = TeamBeliefPolicy(oracle)
    env = make_warehouse_env(8, seed=1, reward_mode=REWARD_MODE)
    td = env.reset()
    spread = 0
    for _ in range(120):
        td = policy(td)
        belief = td["team_belief", "probs"]
        assert torch.allclose(belief.sum((1, 2)), torch.ones(8, dtype=torch.float64), atol=1e-9)
        assert bool((belief >= 0).all())
        pair, column = true_state(oracle, td)
        assert bool((belief[torch.arange(8), pair, column] > 0).all())
        spread += int((belief.amax((1, 2)) < 1).sum())
        td = step_mdp(env.step(td))
    assert spread > 0  # the paper's noise does leave the team unsure at times


def test_exact_observations_make_the_team_policy_the_joint_oracle():
    world = Warehouse(SMALL, observe_correct=1.0)
    oracle = JointOracle(world, gamma=0.9, reward_mode=REWARD_MODE)
    team, joint = TeamBeliefPolicy(oracle), oracle.policy()
    env = make_warehouse_env(16, world=world, seed=2, reward_mode=REWARD_MODE)
    td = env.reset()
    for _ in range(60):
        chosen = team(td)["agents", "action"].clone()
        assert float(td["team_belief", "probs"].amax((1, 2)).min()) == 1.0  # a single state
        assert torch.equal(chosen, joint(td.clone())["agents", "action"])
        td = step_mdp(env.step(td.set(("agents", "action"), chosen)))

    episodes, steps = 200, 50
    env = make_warehouse_env(100, world=world, seed=0, reward_mode=REWARD_MODE)
    out = evaluate_agents(env, TeamBeliefPolicy(oracle), episodes=episodes, steps=steps, seed=4, oracle=oracle)
    error = 4 * out["return_std"] / math.sqrt(episodes) + 1.0
    assert abs(out["return_mean"] - out["oracle_return"]) < error
    for got, want, std in zip(out["delivered"], out["oracle_delivered"], out["delivered_std"], strict=True):
        assert abs(got - want) < 4 * std / math.sqrt(episodes) + 0.1
    assert out["collisions"] == 0


def test_yardstick_is_below_the_joint_oracle_within_monte_carlo_error(noisy_small):
    world, oracle = noisy_small
    episodes, steps = 200, 50
    env = make_warehouse_env(100, world=world, seed=0, reward_mode=REWARD_MODE)
    out = evaluate_agents(env, TeamBeliefPolicy(oracle), episodes=episodes, steps=steps, seed=5, oracle=oracle)
    assert out["return_mean"] <= out["oracle_return"] + 3 * out["return_std"] / math.sqrt(episodes)
    assert out["ratio_to_oracle"] > 0.5  # it does the task: the belief is informative
    assert out["collisions"] == 0


def test_bad_inputs_raise_project_exceptions(noisy_small):
    world, oracle = noisy_small
    team = TeamBelief(oracle)
    obs = torch.tensor([world.starts])
    z = torch.zeros(1, 2, dtype=torch.long)
    with pytest.raises(ConfigError, match="must be a JointOracle, got str"):
        TeamBelief("oracle")
    with pytest.raises(ConfigError, match="must be a JointOracle"):
        TeamBeliefPolicy(None)
    with pytest.raises(ShapeError, match=r"observation must be a long tensor \[B, 2\].*\[2\]"):
        team.reset(obs[0], z)
    with pytest.raises(ConfigError, match="observation ids must lie in 0..5"):
        team.reset(obs + 6, z)
    with pytest.raises(ConfigError, match="z must hold integer ids"):
        team.reset(obs, z.double())
    with pytest.raises(ShapeError, match="observation has 1 rows and z 2"):
        team.reset(obs, torch.zeros(2, 2, dtype=torch.long))
    with pytest.raises(ProbabilityError, match="row 0 perceived the first observations .* probability 0"):
        team.reset(obs, torch.ones(1, 2, dtype=torch.long))  # carrying before any pick-up
    belief = team.reset(obs, z)
    with pytest.raises(ShapeError, match=r"belief must have shape \[1, 30, 8\]"):
        team.update(belief[0], torch.zeros(1, 2, dtype=torch.long), obs, z)
    with pytest.raises(ConfigError, match="actions must lie in 0..4"):
        team.update(belief, torch.full((1, 2), 5), obs, z)
    with pytest.raises(ShapeError, match=r"actions must have shape \[1, 2\]"):
        oracle.predict(belief, torch.zeros(2, dtype=torch.long))
    exact = JointOracle(Warehouse(SMALL, observe_correct=1.0), gamma=0.9, reward_mode=REWARD_MODE)
    far = torch.tensor([[2, 2]])  # agent 0 seen two cells from where it can be after one move
    with pytest.raises(ProbabilityError, match="row 0 perceived observations and automaton states of probability 0"):
        TeamBelief(exact).update(TeamBelief(exact).reset(obs, z), torch.full((1, 2), 4), far, z)
