"""Potential-based shaping by the automaton: the potential, the shaped samples, the recipe's reported returns."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from torchrl_ltl.automata import LDGBA, product_tables
from torchrl_ltl.envs import make_product_env, office_model
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.training import (
    AutomatonShaping,
    ReplayConfig,
    automaton_potential,
    make_automaton_shaping,
    make_replay_buffer,
)

TASK2 = "(!(a | c) U Print) & (!Sply U (a | c)) & F Sply & G !S"
KEYS = ["q", "action", *[("next", k) for k in ("q", "reward", "done", "terminated", "truncated")]]


def test_potential_counts_the_steps_left_to_the_next_reward():
    model = office_model("one_direction", task="task2")
    ldgba = LDGBA.from_ltl(TASK2, aps=model.aps)
    phi = make_automaton_shaping(model, ldgba, scale=10.0, gamma=0.99, reward_mode="frontier").potential
    tables = product_tables(ldgba, reward_mode="frontier")
    q0 = int(tables.initial[0])  # the empty label at the start: Print, then a | c, then Sply are due
    assert phi[ldgba.sink] == 0.0 and phi[q0] == 10.0 and phi.max() == 40.0
    # Each state's potential is one step below its best successor's, on the labels the office emits (one room each).
    names = [()] + [(p,) for p in ldgba.aps]
    labels = torch.tensor([sum(1 << ldgba.aps.index(p) for p in name) for name in names])
    for z in range(tables.num_states):
        if z != ldgba.sink and not (tables.reward[z, labels] > 0).any():
            assert phi[tables.next[z, labels]].max() == phi[z] + 10.0


def test_a_task_that_never_pays_cannot_be_shaped():
    never = LDGBA(["a"], [[1, 1], [1, 1]], [[0, 0], [0, 0]])
    with pytest.raises(ConfigError, match="no rewarded transition is reachable"):
        automaton_potential(product_tables(never), 1.0)


@pytest.mark.parametrize("n_steps", [1, 3])
def test_shaped_samples_add_the_discounted_potential_difference(n_steps):
    model = office_model("one_direction", task="task2")
    env = make_product_env(model, TASK2, num_envs=8, max_steps=30, seed=0)
    shaping = make_automaton_shaping(model, env.transform[0].ldgba, scale=10.0, gamma=0.9, reward_mode="frontier")
    plain, plain_store = make_replay_buffer(ReplayConfig(size=4096, batch_size=64), keys=KEYS, n_steps=n_steps,
                                            gamma=0.9)  # fmt: skip
    shaped, shaped_store = make_replay_buffer(ReplayConfig(size=4096, batch_size=64), keys=KEYS, n_steps=n_steps,
                                              gamma=0.9, shaping=shaping)  # fmt: skip
    torch.manual_seed(0)
    rollout = env.rollout(200, break_when_any_done=False)  # [env, time], as a collector batch
    plain.extend(plain_store(rollout))
    shaped.extend(shaped_store(rollout))
    torch.manual_seed(1)
    a = plain.sample()
    torch.manual_seed(1)  # the same draws: the same transitions from the same contents
    b = shaped.sample()
    assert torch.equal(a["q"], b["q"]) and torch.equal(a["next", "q"], b["next", "q"])
    phi, steps = shaping.potential, a.get("steps_to_next_obs", torch.ones_like(a["q"]))
    phi_next = phi[a["next", "q"]].masked_fill(a["next", "terminated"].reshape(-1), 0.0)
    expected = a["next", "reward"].reshape(-1) + 0.9 ** steps.reshape(-1) * phi_next - phi[a["q"]]
    assert torch.allclose(b["next", "reward"].reshape(-1), expected.to(b["next", "reward"].dtype))
    assert (b["next", "reward"] != a["next", "reward"]).any()  # the office's start is 3 steps from its reward


def test_shaping_needs_the_automaton_state_in_the_sample():
    shaping = AutomatonShaping(torch.ones(3), gamma=0.9)
    nxt = {"q": torch.zeros(2, dtype=torch.long), "reward": torch.zeros(2, 1), "terminated": torch.zeros(2, 1).bool()}
    with pytest.raises(ConfigError, match="no 'q'.*store it"):
        shaping(TensorDict({"next": nxt}, [2]))
