"""evaluate_agents: the joint oracle's exact numbers through the env, collisions on a scripted case, held
agents, bad input; record_agent_paths / plot_agent_paths."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

import torchrl_ltl.envs.warehouse_env as warehouse_env_module
from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import Warehouse, WarehouseEnv, make_warehouse_env
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.evaluation import JointOracle, evaluate_agents
from torchrl_ltl.evaluation.warehouse_paths import AgentPaths, plot_agent_paths, record_agent_paths
from torchrl_ltl.training import torch_threads

UP, DOWN, RIGHT, LEFT, STAY = range(5)


class Script(TensorDictModuleBase):
    """Plays a fixed list of joint actions, one per call, from the start again after the last one."""

    def __init__(self, actions: list[tuple[int, int]]) -> None:
        super().__init__()
        self.in_keys, self.out_keys = [("agents", "q")], [("agents", "action")]
        self.actions, self.calls = torch.tensor(actions), 0

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        action = self.actions[self.calls % len(self.actions)]
        self.calls += 1
        return td.set(("agents", "action"), action.expand(*td.batch_size, 2).clone())


@pytest.fixture(scope="module")
def oracle() -> JointOracle:
    with torch_threads(1):  # value iteration: thousands of tiny sparse products, fastest on one thread
        return JointOracle()  # the paper's map and automaton, γ 0.99, reward redesign: the recipe's defaults


def test_oracle_policy_reproduces_the_exact_expectations(oracle):
    env = make_warehouse_env(128, seed=0)
    with torch_threads(1):
        out = evaluate_agents(env, oracle.policy(), episodes=256, steps=300, seed=7, oracle=oracle)
        exact = oracle.expected(300)
    assert out["oracle_delivered"] == pytest.approx(exact["delivered"]) and out["episodes"] == 256
    for agent in (0, 1):
        error = out["delivered_std"][agent] / math.sqrt(256)  # about 0.03 boxes
        assert abs(out["delivered"][agent] - exact["delivered"][agent]) < 5 * error + 0.01
        assert out["picked_up"][agent] == pytest.approx(exact["picked_up"][agent], abs=0.2)
        assert out["reward"][agent] == pytest.approx(exact["reward"][agent], rel=0.01)
    assert out["return_mean"] == pytest.approx(exact["return_mean"], rel=0.01)
    assert out["ratio_to_oracle"] == pytest.approx(1.0, abs=0.01)
    assert out["delivered_ratio"] == pytest.approx(1.0, abs=0.01)
    assert out["collisions"] == 0 and out["trap_rate"] == 0.0
    # The output of expected() works as the oracle too; the same seed gives the same episodes.
    with torch_threads(1):
        again = evaluate_agents(env, oracle.policy(), episodes=256, steps=300, seed=7, oracle=exact)
    assert again["delivered"] == out["delivered"] and again["ratio_to_oracle"] == out["ratio_to_oracle"]


# Starts (7, 2) and (7, 5) on the paper's map. Agent 0 walks right into agent 1's cell, waits, steps back;
# agent 1 then walks into agent 0's; both part. With the conflict rule switched off and exact moves, the
# agents share a cell after steps 3, 4 and 6: 3 collisions per episode.
COLLIDING_SCRIPT = [(RIGHT, STAY), (RIGHT, STAY), (RIGHT, STAY), (STAY, STAY), (LEFT, STAY), (STAY, LEFT),
                    (LEFT, STAY), (STAY, STAY)]  # fmt: skip


def test_collisions_counted_on_a_scripted_case(monkeypatch):
    exact = Warehouse(move_success=1.0)
    monkeypatch.setattr(warehouse_env_module, "resolve_moves", lambda cells, targets: targets)  # no conflict rule
    env = make_warehouse_env(2, world=exact, seed=0)
    # 3 episodes on 2 envs: two batches, the first 3 episodes scored.
    out = evaluate_agents(env, Script(COLLIDING_SCRIPT), episodes=3, steps=len(COLLIDING_SCRIPT))
    assert out["collisions"] == 3 * 3 and out["steps"] == 8
    monkeypatch.undo()  # the real rule: agent 0 stays out of agent 1's cell, and vice versa
    env = make_warehouse_env(2, world=exact, seed=0)
    assert evaluate_agents(env, Script(COLLIDING_SCRIPT), episodes=3, steps=8)["collisions"] == 0


def jumps() -> LDGBA:
    """FG a | GF b over (a, b): ε-jumps from q0 to q1 (FG a) and q2 (GF b)."""
    delta = [[0, 0, 0, 0], [3, 1, 3, 1], [2, 2, 2, 2], [3, 3, 3, 3]]
    marks = [[0, 0, 0, 0], [0, 1, 0, 1], [0, 0, 1, 1], [0, 0, 0, 0]]
    return LDGBA(["a", "b"], delta, marks, eps=[[1, 2], [], [], []])


def test_held_agents_perceive_nothing_new_and_joint_holds_are_not_moves():
    world = Warehouse("a . b\n0 . 1", move_success=1.0)  # a at (0, 0), b at (0, 2); agents at (1, 0), (1, 2)
    env = make_warehouse_env(4, world=world, task=jumps(), reward_mode="accepting", seed=0)
    EPS = 6  # the second ε-jump, q0 -> q2 (GF b: accepting on b, never trapped)
    # Step 1: agent 0 picks up on a (label a). Step 2: it jumps, held on a with its label a kept: still one
    # pick-up. Step 3: agent 1 jumps while agent 0 stays. Step 4: both stay.
    script = Script([(UP, STAY), (EPS, STAY), (STAY, EPS), (STAY, STAY)])
    out = evaluate_agents(env, script, episodes=4, steps=4)
    assert out["picked_up"] == (1.0, 0.0) and out["delivered"] == (0.0, 0.0) and out["accepting"] == (0.0, 0.0)
    assert script.calls == 4  # no step held both agents: 4 env steps made the 4 moves
    # A joint ε-step holds the whole world: not a move. Then agent 0 picks up and delivers in 3 moves.
    script = Script([(EPS, EPS), (UP, STAY), (RIGHT, STAY), (RIGHT, STAY)])
    out = evaluate_agents(env, script, episodes=4, steps=3)
    assert script.calls == 4 and out["picked_up"] == (1.0, 0.0) and out["delivered"] == (1.0, 0.0)
    assert out["accepting"] == (1.0, 0.0) and out["reward"] == (10.0, 0.0)  # q2 accepts on b


def test_bad_input(oracle):
    env = make_warehouse_env(2, seed=0)
    policy = oracle.policy()
    with pytest.raises(ConfigError, match="exactly one LDGBAProduct"):
        evaluate_agents(WarehouseEnv(2), policy, episodes=2, steps=5)
    with pytest.raises(ConfigError, match="oracle must be a JointOracle or the output of its expected"):
        evaluate_agents(env, policy, episodes=2, steps=5, oracle=14.6)
    with pytest.raises(ConfigError, match="episodes must be an integer >= 1"):
        evaluate_agents(env, policy, episodes=0, steps=5)
    with pytest.raises(ConfigError, match=r"lack \['c'\]; pass pickup= and delivery="):
        evaluate_agents(env, policy, episodes=2, steps=5, delivery="c")
    jumping = make_warehouse_env(2, task=jumps(), reward_mode="accepting", seed=0)
    twice = Script([(5, STAY), (5, STAY)])  # q1 has no ε-jump: the second one is masked
    with pytest.raises(ConfigError, match=r"the policy chose masked actions \[5, 5\] for agents \[0\]"):
        evaluate_agents(jumping, twice, episodes=2, steps=5)


def test_paths_of_the_oracle_by_round(oracle):
    env = make_warehouse_env(1, seed=0)
    paths = record_agent_paths(env, oracle.policy(), steps=80, seed=3)
    assert len(paths.states) == 81 and paths.num_agents == 2 and paths.visited is None
    rounds = paths.rounds()
    assert rounds[0][0] == 0 and rounds[-1][1] == 80
    assert all(a[1] == b[0] for a, b in zip(rounds, rounds[1:], strict=False))  # the rounds tile the episode
    delivered = torch.tensor(paths.delivered).cumsum(0).amin(-1)
    for index, (_, end, complete) in enumerate(rounds):  # a round ends on the step its last box is delivered
        assert complete == (int(delivered[end - 1]) == index + 1)
    assert sum(complete for *_, complete in rounds) >= 3  # the oracle needs ~21 steps a round
    for agent in (0, 1):  # the automaton steps on each pick-up (q0 -> q1) and each delivery (q1 -> q0)
        changes = sum(paths.q[t + 1][agent] != paths.q[t][agent] for t in range(80))
        assert changes == sum(p[agent] for p in paths.picked_up) + sum(d[agent] for d in paths.delivered)
        assert paths.reward[agent] == 10.0 * changes  # reward redesign: 10 per accepting q change
    fig = plot_agent_paths(oracle.world, paths, rounds=3)
    assert len(fig.axes) == 3 and fig.axes[0].get_title().startswith("round 1: steps 0-")
    labels = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    assert labels[:4] == ["agent 0", "agent 1", "q0", "q1"]
    with pytest.raises(ConfigError, match="2 agents but 1 colours"):
        plot_agent_paths(oracle.world, paths, colours=["red"])


def test_unfinished_round_panel():
    paths = AgentPaths(states=[[37, 40], [38, 40], [38, 40]], q=[[0, 0]] * 3, visited=None,
                       picked_up=[[False, False]] * 2, delivered=[[False, False]] * 2, moved=[[True, True]] * 2,
                       reward=[0.0, 0.0])  # fmt: skip
    assert paths.rounds() == [(0, 2, False)]
    fig = plot_agent_paths(Warehouse(), paths, rounds=3)
    assert len(fig.axes) == 1 and fig.axes[0].get_title() == "steps 0-2 (unfinished round)"
    waits = [t.get_text() for t in fig.axes[0].texts if t.get_text().isdigit()]
    assert waits == ["1", "2"]  # agent 0 stayed once, agent 1 twice
