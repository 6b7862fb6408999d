"""The POMDP bounds: they meet the oracle where the state is observed, and lower <= upper everywhere else."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import step_mdp

from torchrl_ltl.envs import OFFICE_TASKS, PLPOMDP, make_product_env, office_model
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.evaluation import (
    BeliefFilter,
    BeliefPolicy,
    LookaheadValue,
    Oracle,
    collect_beliefs,
    evaluate,
    fast_informed_bound,
    point_based_lower_bound,
    qmdp_bound,
)

TASK = "GF(a & F b) & G !c"


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    # Small tensors: on a shared machine more threads only contend.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


GAMMA = 0.9


def corridor(observe: float = 1.0) -> PLPOMDP:
    """1×5 corridor ``a . c? . b``: moves succeed w.p. 0.8 (else stay); cell 2 shows ``c`` (the trap) w.p. 0.1.

    The agent sees its cell w.p. ``observe``, a neighbour's otherwise (``observe=1``: fully observable).
    """
    n = 5
    idx = torch.arange(n)
    T = torch.zeros(n, 2, n, dtype=torch.float64)
    T[idx, 0, (idx - 1).clamp(min=0)] += 0.8
    T[idx, 1, (idx + 1).clamp(max=n - 1)] += 0.8
    T[idx, :, idx] += 0.2
    obs = torch.eye(n, dtype=torch.float64) * observe
    obs[idx, (idx + 1) % n] += (1 - observe) / 2
    obs[idx, (idx - 1) % n] += (1 - observe) / 2
    labels = {0: {("a",): 1.0}, 2: {("c",): 0.1, (): 0.9}, 4: {("b",): 1.0}}
    return PLPOMDP(T, obs, labels, [0, 1.0, 0, 0, 0], aps=("a", "b", "c"))


@pytest.fixture(scope="module")
def observed():
    belief = BeliefFilter(corridor(1.0), TASK)
    oracle = Oracle(belief.model, belief.ldgba, gamma=GAMMA, tol=1e-9)
    qmdp = qmdp_bound(belief, GAMMA, oracle=oracle)
    fib, _ = fast_informed_bound(belief, GAMMA, tol=1e-9)
    points, z = collect_beliefs(belief, qmdp, episodes=64, steps=40, explore=0.5)
    low, info = point_based_lower_bound(belief, points, z, GAMMA, iterations=400, tol=1e-9)
    return belief, oracle, qmdp, fib, low, info


def test_fully_observable_bounds_meet_the_oracle(observed):
    belief, oracle, qmdp, fib, low, info = observed
    exact = oracle.initial_value()
    assert qmdp.initial_value(belief) == pytest.approx(exact, rel=1e-8)
    assert fib.initial_value(belief) == pytest.approx(exact, rel=1e-8)
    assert low.initial_value(belief) == pytest.approx(exact, rel=1e-6)
    assert info["residual"] < 1e-6
    # Every belief is a point mass: at each (s, z) met, the lower and the upper bound are the oracle's value.
    points, z = collect_beliefs(belief, qmdp, episodes=16, steps=40, explore=0.5, seed=1)
    s = points.argmax(-1)
    torch.testing.assert_close(points.max(-1).values, torch.ones(len(s), dtype=torch.float64))
    values = oracle.values()[s, z]
    torch.testing.assert_close(low.evaluate(points, z)[0], values, rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(fib.evaluate(points, z)[0], values, rtol=1e-8, atol=1e-8)


def test_fully_observable_policies_score_the_oracle(observed):
    belief, oracle, qmdp, fib, low, _ = observed
    steps, episodes = 60, 512
    exact = oracle.expected(steps)
    for value in (qmdp, low):
        env = make_product_env(belief.model, belief.ldgba, num_envs=episodes, seed=0)
        out = evaluate(env, BeliefPolicy(belief, value), episodes=episodes, steps=steps, seed=3)
        error = out["return_std"] / episodes**0.5
        assert abs(out["return_mean"] - exact["return_mean"]) < 4 * error + 1e-9
        assert abs(out["trap_rate"] - exact["trap_rate"]) < 4 * (exact["trap_rate"] / episodes) ** 0.5 + 0.01


@pytest.mark.parametrize("world", ["corridor", "office"])
def test_lower_never_exceeds_upper(world):
    if world == "office":  # one direction seen: the belief spreads, and where the robot is matters
        belief = BeliefFilter(office_model("one_direction"), OFFICE_TASKS["task1"])
    else:
        belief = BeliefFilter(corridor(0.5), TASK)
    oracle = Oracle(belief.model, belief.ldgba, gamma=GAMMA, tol=1e-9)
    qmdp = qmdp_bound(belief, GAMMA, oracle=oracle)
    fib, _ = fast_informed_bound(belief, GAMMA, tol=1e-9)
    points, z = collect_beliefs(belief, qmdp, episodes=32, steps=30, explore=0.3, max_points=200)
    low, _ = point_based_lower_bound(belief, points, z, GAMMA, iterations=100)
    # At the collected points and at beliefs no solver saw.
    mixed = torch.distributions.Dirichlet(torch.ones(belief.num_states, dtype=torch.float64)).sample((64,))
    for b, zz in ((points, z), (mixed, z[torch.randint(len(z), (64,))])):
        lower, upper, top = low.evaluate(b, zz)[0], fib.evaluate(b, zz)[0], qmdp.evaluate(b, zz)[0]
        assert (lower <= upper + 1e-9).all() and (upper <= top + 1e-9).all()
    assert low.initial_value(belief) <= fib.initial_value(belief) <= qmdp.initial_value(belief) + 1e-9
    assert qmdp.initial_value(belief) <= oracle.initial_value() + 1e-9
    if world == "office":  # hidden state costs something there: the informed bound is strictly below the oracle
        assert fib.initial_value(belief) < oracle.initial_value() - 1e-3


def test_policy_restarts_rows_flagged_by_is_init():
    belief = BeliefFilter(corridor(0.8), TASK)
    policy = BeliefPolicy(belief, qmdp_bound(belief, GAMMA))
    env = make_product_env(belief.model, belief.ldgba, num_envs=3, seed=0)
    td = policy(env.reset())
    assert td["belief", "probs"].shape == (3, 5) and td["action"].shape == (3,)
    fresh = belief.reset(td["observation_index"], td["q"] * belief.tables.num_visited + td.get("visited", 0))
    torch.testing.assert_close(td["belief", "probs"], fresh)
    td = step_mdp(env.step(td))
    td["_reset"] = torch.tensor([[True], [False], [False]])
    td.update(env.reset(td))  # a partial reset of row 0, as a collector does
    td["is_init"] = torch.tensor([True, False, False])
    before = td["belief"].clone()
    td = policy(td)
    z = td["q"] * belief.tables.num_visited + td.get("visited", 0)
    torch.testing.assert_close(td["belief", "probs"][0], belief.reset(td["observation_index"][:1], z[:1])[0])
    # The other rows went on from their beliefs.
    carried, _ = belief.update(
        before["probs"][1:], before["z"][1:], before["action"][1:], td["observation_index"][1:], z[1:]
    )
    torch.testing.assert_close(td["belief", "probs"][1:], carried)


def test_bad_arguments():
    belief = BeliefFilter(corridor(0.8), TASK)
    with pytest.raises(ConfigError, match="gamma=1.0"):
        qmdp_bound(belief, 1.0)
    with pytest.raises(ConfigError, match="max_iter=0"):
        fast_informed_bound(belief, GAMMA, max_iter=0)
    with pytest.raises(ConfigError, match=r"beliefs must be \[P, S=5\]"):
        point_based_lower_bound(belief, torch.ones(2, 4), torch.zeros(2, dtype=torch.long), GAMMA)
    with pytest.raises(ConfigError, match="explore=2"):
        collect_beliefs(belief, qmdp_bound(belief, GAMMA), episodes=2, steps=2, explore=2)
    other = Oracle(belief.model, belief.ldgba, gamma=0.5)
    with pytest.raises(ConfigError, match="same product"):
        qmdp_bound(belief, GAMMA, oracle=other)


def test_lookahead_backs_up_a_bound(observed):
    belief, oracle, qmdp, fib, low, _ = observed
    points, z = collect_beliefs(belief, qmdp, episodes=8, steps=30, explore=0.5, seed=2)
    # Observed state: one exact backup of the exact value is the exact value.
    look = LookaheadValue(belief, fib, GAMMA)
    torch.testing.assert_close(look.evaluate(points, z)[0], fib.evaluate(points, z)[0], rtol=1e-8, atol=1e-8)
    # Hidden state: the exact backup of the informed bound stays below it (its operator is looser).
    hidden = BeliefFilter(office_model("one_direction"), OFFICE_TASKS["task1"])
    upper, _ = fast_informed_bound(hidden, GAMMA, tol=1e-8)
    points, z = collect_beliefs(hidden, upper, episodes=8, steps=30, explore=0.3)
    backed = LookaheadValue(hidden, upper, GAMMA).evaluate(points, z)[0]
    assert (backed <= upper.evaluate(points, z)[0] + 1e-6).all()
