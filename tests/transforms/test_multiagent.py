"""The transforms on per-agent keys: one product over the agent dim equals one product per agent; windows,
histories and the partner message on ``[N, agents, ...]`` data; TorchRL's transform checks; bad input."""

from __future__ import annotations

from functools import partial

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import Compose, ParallelEnv, SerialEnv, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from torchrl_ltl.envs import WarehouseEnv, make_warehouse_env, warehouse_automaton
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.transforms import PAD_ID, AutomatonHistory, LDGBAProduct, ObservationWindow, PartnerMessage

A = "agents"
PRODUCT_KEYS = ("label", "action", "q", "visited", "action_mask", "accepting", "epsilon_step", "hold", "reward")


def agent_product(ldgba, **kwargs) -> LDGBAProduct:
    """A product on the per-agent keys under ``"agents"``."""
    return LDGBAProduct(ldgba, **{f"{name}_key": (A, name) for name in PRODUCT_KEYS}, **kwargs)


def warehouse_stack(obs_window: int = 3, history: int = 3, **kwargs) -> Compose:
    return Compose(
        agent_product(warehouse_automaton(), reward_mode="redesign", **kwargs),
        ObservationWindow(obs_window, (A, "observation"), (A, "observation_window")),
        AutomatonHistory(history, (A, "q"), (A, "q_history")),
        PartnerMessage(),
    )


def transition(batch, root: dict, nxt: dict) -> TensorDict:
    """A transition with the per-agent entries under ``"agents"`` (batch ``batch + [2]``)."""
    group = [*batch, 2]
    td = TensorDict({A: TensorDict(root, group)}, batch)
    done = {k: torch.zeros(*batch, 1, dtype=torch.bool) for k in ("done", "terminated")}
    return td.set("next", TensorDict({A: TensorDict(nxt, group), **done}, batch))


# --- one product over the agent dim == one product per agent ----------------------------------------------
@pytest.mark.parametrize(("name", "reward_mode"), [("task2", "accepting"), ("gf_a_gf_b", "frontier")])
def test_agents_step_independently(automata, name, reward_mode):
    """Random per-agent label streams through the agent-dim product and through a plain product per agent."""
    ldgba = automata[name]()
    aps = ldgba.aps
    joint = agent_product(ldgba, aps=aps, num_actions=4, reward_mode=reward_mode)
    single = LDGBAProduct(ldgba, aps=aps, num_actions=4, reward_mode=reward_mode)
    frontier = joint.tables.num_visited > 1
    g = torch.Generator().manual_seed(0)
    n, steps = 64, 30
    # Sparse labels (mostly empty), so that q changes now and then and the sink is not reached at once.
    labels = torch.randint(2 ** len(aps), (steps + 1, n, 2), generator=g)
    labels = labels * (torch.rand(steps + 1, n, 2, generator=g) < 0.3)
    td = joint._reset(TensorDict({}, [n]), TensorDict({A: TensorDict({"label": labels[0]}, [n, 2])}, [n]))
    per_agent = [single._reset(TensorDict({}, [n]), TensorDict({"label": labels[0, :, i]}, [n])) for i in range(2)]
    sinks_seen = 0
    for t in range(1, steps + 1):
        nxt = joint._step(td, transition([n], {}, {"label": labels[t], "reward": torch.zeros(n, 2, 1)})["next"].clone())
        terminated = torch.zeros(n, 1, dtype=torch.bool)
        for i in range(2):
            one = single._step(
                per_agent[i],
                TensorDict(
                    {
                        "label": labels[t, :, i],
                        "reward": torch.zeros(n, 1),
                        "done": torch.zeros(n, 1, dtype=torch.bool),
                        "terminated": torch.zeros(n, 1, dtype=torch.bool),
                    },
                    [n],
                ),
            )
            for key in ("q", "accepting", "reward", "action_mask") + (("visited",) if frontier else ()):
                assert torch.equal(nxt[A, key][:, i], one[key]), (t, i, key)
            terminated |= one["terminated"]
            per_agent[i] = one
        assert torch.equal(nxt["terminated"], terminated) and torch.equal(nxt["done"], terminated)
        sinks_seen += int(terminated.sum())
        td = TensorDict({A: nxt[A].select("q", *(("visited",) if frontier else ()))}, [n])
    if ldgba.sink is not None:
        assert 0 < sinks_seen  # the OR over agents was exercised


def test_each_agent_jumps_alone(eps_task):
    """ε actions hold exactly the agents that take them; the other agent's automaton reads its label."""
    product = agent_product(eps_task(), aps=("a", "b"), num_actions=4)
    td = product._reset(
        TensorDict({}, [2]), TensorDict({A: TensorDict({"label": torch.zeros(2, 2).long()}, [2, 2])}, [2])
    )
    assert td[A, "action_mask"].shape == (2, 2, 6) and (td[A, "q"] == 0).all()
    td[A, "action"] = torch.tensor([[5, 0], [1, 4]])  # row 0: agent 0 jumps to q2; row 1: agent 1 to q1
    td = product._inv_call(td)
    assert td[A, "hold"].tolist() == [[True, False], [False, True]] and td[A, "action"].tolist() == [[0, 0], [1, 0]]
    nxt = product._step(
        td, transition([2], {}, {"label": torch.tensor([[2, 2], [2, 2]]), "reward": torch.zeros(2, 2, 1)})["next"]
    )
    assert nxt[A, "q"].tolist() == [[2, 0], [0, 1]]
    assert nxt[A, "epsilon_step"].tolist() == [[True, False], [False, True]]


def test_window_and_history_per_agent():
    window = ObservationWindow(3, (A, "observation"), (A, "observation_window"))
    history = AutomatonHistory(2, (A, "q"), (A, "q_history"))
    obs0 = torch.arange(4.0).view(1, 2, 2)  # [N=1, agents, F=2]
    reset = TensorDict({A: TensorDict({"observation": obs0, "q": torch.tensor([[0, 1]])}, [1, 2])}, [1])
    td = history._reset(TensorDict({}, [1]), window._reset(TensorDict({}, [1]), reset))
    assert td[A, "observation_window"].shape == (1, 2, 3, 2)
    assert (td[A, "observation_window"] == obs0[:, :, None]).all()  # agent i's window holds agent i's obs
    assert td[A, "q_history"].tolist() == [[[PAD_ID, 0], [PAD_ID, 1]]]
    obs1 = obs0 + 10
    step = transition(
        [1], {}, {"observation": obs1, "q": torch.tensor([[1, 1]]), "epsilon_step": torch.tensor([[False, True]])}
    )
    nxt = history._step(td, window._step(td, step["next"]))
    assert nxt[A, "observation_window"][0, 0].tolist() == [[0, 1], [0, 1], [10, 11]]
    assert nxt[A, "observation_window"][0, 1].tolist() == [[2, 3]] * 3  # agent 1 was held: frozen
    assert nxt[A, "q_history"].tolist() == [[[0, 1], [PAD_ID, 1]]]  # each appends on its own change


# --- the message --------------------------------------------------------------------------------------------
def test_message_is_the_partner_entry_root_and_next():
    hist = torch.tensor([[[PAD_ID, 0, 1], [PAD_ID, PAD_ID, 0]]])
    td = transition([1], {"q_history": hist}, {"q_history": hist.flip(1)})
    out = PartnerMessage()(td)
    assert torch.equal(out[A, "partner_q_history"], hist.flip(1))
    assert torch.equal(out["next", A, "partner_q_history"], hist)
    # any leading batch, e.g. a collector's [envs, time] and three agents in a ring
    three = TensorDict({A: TensorDict({"x": torch.arange(24).view(2, 4, 3)}, [2, 4, 3])}, [2, 4])
    ring = PartnerMessage((A, "x"), (A, "heard"), partners=[2, 0, 1])(three)[A, "heard"]
    assert torch.equal(ring, three[A, "x"][..., [2, 0, 1]])


def test_message_in_a_replay_buffer():
    env = TransformedEnv(WarehouseEnv(4, max_steps=5, seed=0), warehouse_stack())
    data = env.rollout(12, break_when_any_done=False)
    rb = ReplayBuffer(storage=LazyTensorStorage(100))
    rb.extend(data.reshape(-1).exclude((A, "partner_q_history"), ("next", A, "partner_q_history")))
    sample = PartnerMessage()(rb.sample(32))  # recomputed offline, root and next
    for prefix in ((), ("next",)):
        heard = sample[(*prefix, A, "partner_q_history")]
        assert torch.equal(heard, sample[(*prefix, A, "q_history")].flip(1))


# --- TorchRL's transform template -------------------------------------------------------------------------------
class TestTransformSet:
    def test_single_trans_env_check(self):
        check_env_specs(TransformedEnv(WarehouseEnv(3, seed=0), warehouse_stack()))

    def test_serial_trans_env_check(self):
        env = SerialEnv(2, partial(make_warehouse_env, 2, seed=0))
        check_env_specs(env)
        data = env.rollout(4)
        assert data[A, "observation_window"].shape == (2, 2, 4, 2, 5, 16)  # [workers, envs, time, agents, W, F]
        assert torch.equal(data[A, "partner_q_history"], data[A, "q_history"].flip(-2))

    def test_trans_serial_env_check(self):
        env = TransformedEnv(SerialEnv(2, partial(WarehouseEnv, 2, seed=0)), warehouse_stack(aps=("a", "b")))
        check_env_specs(env)

    def test_trans_parallel_env_check(self):
        env = TransformedEnv(
            ParallelEnv(2, partial(WarehouseEnv, 2, seed=0), mp_start_method="fork"), warehouse_stack(aps=("a", "b"))
        )
        try:
            check_env_specs(env)
            data = env.rollout(6, break_when_any_done=False)
            assert torch.equal(data[A, "partner_q_history"], data[A, "q_history"].flip(-2))
        finally:
            env.close()

    def test_transform_compose_and_no_env(self):
        product = agent_product(warehouse_automaton(), aps=("a", "b"), num_actions=5, reward_mode="redesign")
        labels = torch.tensor([[1, 0], [0, 2]])
        td = Compose(product)._reset(TensorDict({}, [2]), TensorDict({A: TensorDict({"label": labels}, [2, 2])}, [2]))
        assert td[A, "q"].tolist() == [[1, 0], [0, 0]] and td[A, "accepting"].shape == (2, 2, 1)

    def test_partial_reset_keeps_other_rows(self):
        env = TransformedEnv(WarehouseEnv(4, seed=0), warehouse_stack())
        td = env.reset()
        for _ in range(6):
            td["agents", "action"] = torch.randint(5, (4, 2))
            td = step_mdp(env.step(td))
        before = td.clone()
        reset = torch.tensor([[True], [False], [True], [False]])
        after = env.reset(td.clone().set("_reset", reset))
        for key in ("q", "q_history", "observation_window", "partner_q_history"):
            assert torch.equal(after[A, key][1::2], before[A, key][1::2]), key
        assert (after[A, "q_history"][::2, :, :-1] == PAD_ID).all()
        assert torch.equal(after[A, "partner_q_history"], after[A, "q_history"].flip(1))


# --- bad input ------------------------------------------------------------------------------------------------
def test_bad_keys_and_shapes():
    with pytest.raises(ConfigError, match=r"in_key='q_history' must be a key inside an agent group"):
        PartnerMessage("q_history")
    with pytest.raises(ConfigError, match="must be in the same agent group"):
        PartnerMessage((A, "q_history"), ("team", "heard"))
    for partners in ([0, 1], [1, 2], "10", [1.0, 0.0]):
        with pytest.raises(ConfigError, match="partners"):
            PartnerMessage(partners=partners)
    three = TensorDict({A: TensorDict({"q_history": torch.zeros(1, 3, 2).long()}, [1, 3])}, [1])
    with pytest.raises(ConfigError, match="has 3 agents; the default partners"):
        PartnerMessage()(three)
    with pytest.raises(ConfigError, match=r"partners=\[1, 0\] names 2 agents but the group"):
        PartnerMessage(partners=[1, 0])(three)
    with pytest.raises(ConfigError, match=r"has no \('agents', 'q_history'\)"):
        _ = TransformedEnv(WarehouseEnv(2, seed=0), PartnerMessage()).observation_spec
    # an entry that is not one label per agent: the automata would not know whose move it is
    bad_label = LDGBAProduct(warehouse_automaton(), label_key=(A, "observation"), action_key=(A, "action"))
    with pytest.raises(ConfigError, match=r"'observation'\) has shape \[2, 2, 16\] but its \('agents', 'action'\)"):
        _ = TransformedEnv(WarehouseEnv(2, seed=0), bad_label).observation_spec
