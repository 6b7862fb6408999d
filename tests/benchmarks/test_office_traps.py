"""benchmarks/office_traps.py: each step into the rejecting sink, commanded or slipped, seen from the belief."""

from __future__ import annotations

import pytest
import torch
from tensordict.nn import TensorDictModule

from torchrl_ltl.envs import make_product_env, office_model
from torchrl_ltl.evaluation import BeliefFilter, Oracle, qmdp_bound

from .conftest import import_benchmark

TASK1 = "GF(Print & F(a | c)) & G !S"


@pytest.fixture(scope="module")
def office():
    traps = import_benchmark("office_traps")
    model = office_model("one_direction")
    belief = BeliefFilter(model, TASK1)
    env = make_product_env(model, belief.ldgba, num_envs=32, seed=0)
    return traps, model, belief, env


def test_the_oracle_only_slips_and_pressing_right_from_office_b_walks_into_s(office):
    traps, model, belief, env = office
    oracle = traps.diagnose(traps.rollout(env, Oracle(model, belief.ldgba, gamma=0.99).policy(), steps=60, seed=1),
                            belief, window=5)  # fmt: skip
    assert oracle["commanded"] == 0 and oracle["trap_rate"] < 0.2
    assert oracle["slips"] == round(oracle["trap_rate"] * 32)

    # b (1, 0) -> right -> hallway (1, 1) -> right -> S (1, 2): nearly every episode commands its way in.
    right = TensorDictModule(lambda mask: torch.full(mask.shape[:-1], 2), ["action_mask"], ["action"])
    pressing = traps.diagnose(traps.rollout(env, right, steps=60, seed=1), belief, window=5,
                              value=qmdp_bound(belief, 0.99))  # fmt: skip
    assert model.action_names[2] == "right"
    assert pressing["trap_rate"] > 0.8 and pressing["commanded"] > 3 * pressing["slips"]
    assert max(pressing["entry_cells"], key=pressing["entry_cells"].get) == "(1, 1)"
    assert pressing["expected_entries_per_episode"] > 0.8
    # where it pressed into S, its belief mostly knew it stood at (1, 1), and the belief policy would not press on
    assert max(pressing["commanded_believed_cells"], key=pressing["commanded_believed_cells"].get) == "(1, 1)"
    hedges = pressing["commanded_belief_policy_actions"]
    assert sum(hedges.values()) == pressing["commanded"] and max(hedges, key=hedges.get) != "right"


def test_a_window_as_long_as_the_episode_knows_what_the_exact_belief_knows(office):
    traps, model, belief, env = office
    right = TensorDictModule(lambda mask: torch.full(mask.shape[:-1], 2), ["action_mask"], ["action"])
    data = traps.rollout(env, right, steps=60, seed=1)
    whole, short = traps.diagnose(data, belief, window=60), traps.diagnose(data, belief, window=1)
    assert whole["entry_window_true_state_mass"] == pytest.approx(whole["entry_true_state_mass"], abs=1e-9)
    assert whole["commanded_window_believed_risk"] == pytest.approx(whole["commanded_believed_risk"], abs=1e-9)
    # one percept from a uniform prior knows less of where the agent stands than its whole history
    assert short["entry_window_true_state_mass"] < whole["entry_true_state_mass"]
