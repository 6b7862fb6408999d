"""evaluate: the oracle rolled out through the product env agrees with its exact and Monte-Carlo values."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from torchrl_ltl.automata import LDGBA, authors_automaton
from torchrl_ltl.envs import Cell, GridWorld, PLPOMDPEnv, make_product_env, paper_gridworld
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.evaluation import Oracle, evaluate


def fg_a_or_gf_a_gf_b() -> LDGBA:
    """FG a | (GF a & GF b) over (a, b, c), two acceptance sets; c leads to the sink q3.

    q0 jumps to q1 (FG a: every a-step carries both sets) or to q2 (wait for a, set 0) / q4 (wait for b,
    set 1; staying in a there repeats set 0). The three reward modes pay differently for q4's a-loop
    and q1's loop, so their optimal policies differ.
    """
    delta, marks = [[0] * 8 for _ in range(5)], [[0] * 8 for _ in range(5)]
    for label in range(8):
        a, b, c = label & 1, label >> 1 & 1, label >> 2 & 1
        delta[0][label] = 3 if c else 0
        delta[1][label], marks[1][label] = (1, 3) if a and not c else (3, 0)
        delta[2][label], marks[2][label] = (3, 0) if c else (4, 1) if a else (2, 0)
        delta[3][label] = 3
        delta[4][label], marks[4][label] = (3, 0) if c else (2, 2 | a) if b else (4, a)
    return LDGBA(["a", "b", "c"], delta, marks, eps=[[1, 2], [], [], [], []], num_sets=2)


def small_world():
    """A 3×4 noisy grid with a dynamic ``a`` and a trap ``c``."""
    return GridWorld(
        """
        a . . b
        . c . .
        . . . a
        """,
        legend={"a": Cell({"a": 0.8, (): 0.2}), "b": Cell("b"), "c": Cell("c", trap=True)},
    ).model


def _agree(measured: dict, reference: float, reference_se: float = 0.0) -> None:
    se = measured["return_std"] / measured["episodes"] ** 0.5
    assert abs(measured["return_mean"] - reference) <= 5 * (se**2 + reference_se**2) ** 0.5 + 1e-9


@pytest.fixture(scope="module")
def task2_oracle():
    return Oracle(paper_gridworld("task"), authors_automaton("task2"), gamma=0.99)


def test_task2_oracle_through_the_product_env(task2_oracle):
    steps, episodes = 600, 128
    exact = task2_oracle.expected(steps)
    direct = task2_oracle.rollout(episodes=episodes, steps=steps, seed=1)
    env = make_product_env(paper_gridworld("task"), authors_automaton("task2"), num_envs=episodes)
    out = evaluate(env, task2_oracle.policy(), episodes=episodes, steps=steps, seed=2, oracle=task2_oracle)
    assert out["episodes"] == episodes and out["steps"] == steps
    _agree(out, exact["return_mean"])
    _agree(out, direct["return_mean"], direct["return_std"] / episodes**0.5)
    assert out["accepting_mean"] * 10 == pytest.approx(out["return_mean"])
    assert out["trap_rate"] == exact["trap_rate"] == 0.0
    assert out["ratio_to_oracle"] == pytest.approx(out["return_mean"] / exact["return_mean"])


@pytest.mark.parametrize("reward_mode", ["accepting", "redesign", "frontier"])
def test_epsilon_world_each_reward_mode(reward_mode):
    world, task = small_world(), fg_a_or_gf_a_gf_b()
    oracle = Oracle(world, task, gamma=0.9, reward_mode=reward_mode)
    assert (oracle.actions()[:, 0] >= world.num_actions).any()  # the oracle does take ε-jumps here
    steps, episodes = 30, 1200
    exact = oracle.expected(steps)
    env = make_product_env(world, task, num_envs=500, reward_mode=reward_mode)  # 3 batches, the last partial
    out = evaluate(env, oracle.policy(), episodes=episodes, steps=steps, seed=0, oracle=oracle)
    _agree(out, exact["return_mean"])
    assert (
        abs(out["trap_rate"] - exact["trap_rate"])
        <= 5 * (exact["trap_rate"] * (1 - exact["trap_rate"]) / episodes) ** 0.5 + 1e-9
    )
    direct = oracle.rollout(episodes=episodes, steps=steps, seed=4)
    _agree(out, direct["return_mean"], direct["return_std"] / episodes**0.5)


class _Fixed(TensorDictModuleBase):
    """Always the same action."""

    in_keys, out_keys = ["q"], ["action"]

    def __init__(self, action: int) -> None:
        super().__init__()
        self.action = action

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict.set("action", torch.full_like(tensordict.get("q"), self.action))


def test_trap_rate_and_non_oracle_policies():
    # Walking up from the start next to the trap: everyone enters c, returns 0; the oracle agrees.
    world = GridWorld(
        "c\n.\na", legend={"c": Cell("c", trap=True), "a": Cell("a")}, start=(1, 0), move_success=1.0
    ).model
    labels = torch.arange(4)
    task = LDGBA(
        ["a", "c"], [torch.where(labels >= 2, 1, 0).tolist(), [1] * 4], [((labels == 1).long()).tolist(), [0] * 4]
    )
    up = _Fixed(0)
    env = make_product_env(world, task, num_envs=8)
    out = evaluate(env, up, episodes=8, steps=5)
    oracle = Oracle(world, task, gamma=0.9)
    assert out["trap_rate"] == 1.0 and out["return_mean"] == 0.0
    assert oracle.expected(5, actions=torch.zeros_like(oracle.actions()))["trap_rate"] == 1.0
    down = evaluate(env, _Fixed(2), episodes=8, steps=5)
    assert down["trap_rate"] == 0.0 and down["return_mean"] == 50.0 and down["accepting_mean"] == 5.0


def test_same_seed_same_episodes_and_global_rng_untouched():
    world, task = small_world(), fg_a_or_gf_a_gf_b()
    oracle = Oracle(world, task, gamma=0.9)
    env = make_product_env(world, task, num_envs=64, epsilon="random", epsilon_prob=0.3)
    moves = oracle.policy(moves_only=True)
    torch.manual_seed(123)
    first = evaluate(env, moves, episodes=100, steps=20, seed=5)
    after = torch.rand(1)
    torch.manual_seed(123)
    assert evaluate(env, moves, episodes=100, steps=20, seed=5) == first
    assert torch.equal(torch.rand(1), after)
    assert evaluate(env, moves, episodes=100, steps=20, seed=6) != first


def test_bad_input():
    world, task = small_world(), fg_a_or_gf_a_gf_b()
    env = make_product_env(world, task, num_envs=4)
    policy = Oracle(world, task, gamma=0.9).policy()
    with pytest.raises(ConfigError, match="episodes must be an integer >= 1, got 0"):
        evaluate(env, policy, episodes=0, steps=5)
    with pytest.raises(ConfigError, match="steps must be an integer >= 1, got 2.5"):
        evaluate(env, policy, episodes=4, steps=2.5)
    with pytest.raises(ConfigError, match="exactly one LDGBAProduct"):
        evaluate(PLPOMDPEnv(world, num_envs=4), policy, episodes=4, steps=5)
    with pytest.raises(ConfigError, match="oracle must be an Oracle or its expected return, got str"):
        evaluate(env, policy, episodes=4, steps=5, oracle="best")
    with pytest.raises(ConfigError, match=r"the policy chose masked actions \[5, 5, 5, 5\]"):
        evaluate(env, _Fixed(5), episodes=4, steps=5)  # ε-jump 1 is masked once q has left q0
