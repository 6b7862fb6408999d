"""Per-agent Q-networks on the warehouse stack: the message network, independent actors, acting agent by
agent, one DQNLoss per agent on a collector's replay batch with nested keys, bad input."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import DQNLoss, HardUpdate

from torchrl_ltl.automata import LDGBA
from torchrl_ltl.envs import WarehouseEnv, make_product_env, make_warehouse_env, paper_gridworld, warehouse_automaton
from torchrl_ltl.errors import ConfigError, ShapeError
from torchrl_ltl.modules import (
    AgentwisePolicy,
    DualLSTMQNet,
    MessageDualLSTMQNet,
    agent_transitions,
    make_agent_q_actors,
    make_egreedy_module,
)
from torchrl_ltl.transforms import AutomatonHistory, LDGBAProduct, ObservationWindow

A = "agents"


def jumps() -> LDGBA:
    """FG a | GF b over (a, b): ε-jumps from q0, so the action masks differ between agents and steps."""
    delta = [[0, 0, 0, 0], [3, 1, 3, 1], [2, 2, 2, 2], [3, 3, 3, 3]]
    marks = [[0, 0, 0, 0], [0, 1, 0, 1], [0, 0, 1, 1], [0, 0, 0, 0]]
    return LDGBA(["a", "b"], delta, marks, eps=[[1, 2], [], [], []])


def test_the_dual_lstm_reads_agent_batches_slice_by_slice():
    torch.manual_seed(0)
    net = DualLSTMQNet(16, 5, 2)
    window, history = torch.rand(4, 2, 5, 16), torch.randint(-1, 2, (4, 2, 3))
    q = net(window, history)
    assert q.shape == (4, 2, 5)
    for i in range(2):
        assert torch.allclose(q[:, i], net(window[:, i], history[:, i]), atol=1e-6)


def test_the_message_network_reads_the_partner_history():
    torch.manual_seed(0)
    net = MessageDualLSTMQNet(16, 5, 2, partner_hidden=6, history_encoding="embedding", embedding_dim=3)
    assert net.partner_lstm.hidden_size == 6 and net.partner_encoder.encoding == "embedding"
    assert net.head[0].in_features == 20 + 8 + 6
    window, own = torch.rand(4, 2, 5, 16), torch.randint(-1, 2, (4, 2, 3))
    partner = torch.randint(-1, 2, (4, 2, 3))
    q = net(window, own, partner)
    assert q.shape == (4, 2, 5)
    other = net(window, own, (partner + 1) % 2)  # another message, same own inputs
    changed = (other - q).abs().amax(-1) > 1e-6
    assert changed.any()  # the message is an input that matters
    with pytest.raises(ShapeError, match="the partner history must have shape"):
        net(window, own, partner[:, 0])
    with pytest.raises(ShapeError, match="the partner history has length 2"):
        MessageDualLSTMQNet(16, 5, 2, history_length=3)(window, own, partner[..., :2])
    with pytest.raises(ConfigError, match="partner_hidden must be an integer >= 1"):
        MessageDualLSTMQNet(16, 5, 2, partner_hidden=0)


def test_each_agent_gets_its_own_network():
    env = make_warehouse_env(2, history_size=4, seed=0)
    actors = make_agent_q_actors(env)
    assert len(actors) == 2
    nets = [actor.module[0].module for actor in actors]
    assert all(type(net) is MessageDualLSTMQNet for net in nets)
    assert nets[0].history_length == 4 and nets[0].window_length == 5 and nets[0].num_actions == 5
    assert actors[0].in_keys == ["observation_window", "q_history", "partner_q_history", "action_mask"]
    params = [list(actor.parameters()) for actor in actors]
    assert len(params[0]) == len(params[1]) > 0
    ids = [{id(p) for p in ps} for ps in params]
    storages = [{p.untyped_storage().data_ptr() for p in ps} for ps in params]
    assert not ids[0] & ids[1] and not storages[0] & storages[1]
    assert any(not torch.equal(p, q) for p, q in zip(*params, strict=True))  # separately initialised
    with torch.no_grad():
        before = [p.clone() for p in params[1]]
        for p in params[0]:
            p.add_(1.0)
    assert all(torch.equal(p, b) for p, b in zip(params[1], before, strict=True))
    silent = make_agent_q_actors(env, message=False)  # the no-communication ablation
    assert type(silent[0].module[0].module) is DualLSTMQNet and "partner_q_history" not in silent[0].in_keys


def test_the_policy_acts_agent_by_agent_within_the_masks():
    env = make_warehouse_env(64, task=jumps(), reward_mode="accepting", seed=0)
    actors = make_agent_q_actors(env)
    for actor in actors:  # make the (often masked) ε-jumps the raw favourites, so a mask leak would show
        with torch.no_grad():
            actor.module[0].module.head[-1].bias[5:] += 100.0
    policy = AgentwisePolicy(actors)
    assert policy.in_keys[:3] == [(A, "observation_window"), (A, "q_history"), (A, "partner_q_history")]
    td = env.reset()
    td[A, "q"] = torch.randint(0, 2, (64, 2)) * 2  # q0 (jumps allowed) or q2 (none): varied masks
    td[A, "action_mask"] = torch.cat(
        [torch.ones(64, 2, 5, dtype=torch.bool), (td[A, "q"] == 0)[..., None].expand(-1, -1, 2)], -1
    )
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = policy(td.clone())
    action = out[A, "action"]
    assert action.shape == (64, 2) and td[A, "action_mask"].gather(-1, action[..., None]).all()
    for i, actor in enumerate(actors):
        alone = actor(td[A][:, i].clone())
        assert torch.equal(out[A, "action"][:, i], alone["action"])
        assert torch.allclose(out[A, "action_value"][:, i], alone["action_value"])


def test_one_dqn_loss_per_agent_on_a_replay_batch():
    torch.manual_seed(0)
    env = make_warehouse_env(4, max_steps=12, seed=0)
    actors = make_agent_q_actors(env)
    explore = [TensorDictSequential(actor, make_egreedy_module(actor, eps_init=0.5, eps_end=0.5)) for actor in actors]
    collector = Collector(
        env,
        AgentwisePolicy(explore),
        frames_per_batch=4 * 20,
        total_frames=4 * 20,
        auto_register_policy_transforms=False,
    )
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(1000))
    for batch in collector:
        rb.extend(batch.reshape(-1))
    collector.shutdown()
    sample = rb.sample(64)
    assert sample["next", A, "reward"].shape == (64, 2, 1) and sample["next", "done"].shape == (64, 1)
    for i, actor in enumerate(actors):
        loss = DQNLoss(actor, delay_value=True)
        loss.make_value_estimator(gamma=0.99)
        updater = HardUpdate(loss, value_network_update_interval=1)
        view = agent_transitions(sample, i)
        assert torch.equal(view["next", "reward"], sample["next", A, "reward"][:, i])
        assert torch.equal(view["next", "terminated"], sample["next", "terminated"])
        assert torch.equal(view["action"], sample[A, "action"][:, i])
        for each in actors:
            each.zero_grad(set_to_none=True)
        out = loss(view)
        assert torch.isfinite(out["loss"])
        out["loss"].backward()
        assert all(p.grad is None for p in actors[1 - i].parameters())  # nothing flowed into the partner
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in actor.parameters())
        torch.optim.Adam(actor.parameters(), lr=1e-3).step()
        updater.step()  # the target network copies this agent's network, and only it
        target = loss.target_value_network_params.flatten_keys()
        for name, own in loss.value_network_params.flatten_keys().items():
            assert torch.equal(target[name], own)
        partner = dict(actors[1 - i].named_parameters())
        assert set(partner) <= set(target.keys()) and any(not torch.equal(target[n], p) for n, p in partner.items())


# --- bad input ----------------------------------------------------------------------------------------------------
def test_bad_envs_for_the_builder():
    with pytest.raises(ConfigError, match="env must be a TorchRL env"):
        make_agent_q_actors("env")
    single = make_product_env(paper_gridworld("goal"), LDGBA(["a"], [[0, 0]], [[0, 1]]), num_envs=2)
    with pytest.raises(ConfigError, match="has no agent group 'agents'"):
        make_agent_q_actors(single)
    product = LDGBAProduct(
        warehouse_automaton(),
        reward_mode="redesign",
        **{
            f"{k}_key": (A, k)
            for k in ("label", "action", "q", "action_mask", "accepting", "epsilon_step", "hold", "reward")
        },
    )
    window = ObservationWindow(5, (A, "observation"), (A, "observation_window"))
    no_message = TransformedEnv(
        WarehouseEnv(2, seed=0), Compose(product, window, AutomatonHistory(3, (A, "q"), (A, "q_history")))
    )
    with pytest.raises(ConfigError, match=r"no \('agents', 'partner_q_history'\) \(message\)"):
        make_agent_q_actors(no_message)
    assert len(make_agent_q_actors(no_message, message=False)) == 2
    with pytest.raises(ConfigError, match="pad_value=-2 does not match"):
        make_agent_q_actors(make_warehouse_env(2, seed=0), pad_value=-2)
    with pytest.raises(ConfigError, match=r"no \('agents', 'mask'\)"):
        make_agent_q_actors(make_warehouse_env(2, seed=0), action_mask_key="mask")


def test_bad_policies_and_views():
    env = make_warehouse_env(2, seed=0)
    actors = make_agent_q_actors(env)
    with pytest.raises(ConfigError, match="non-empty sequence of tensordict modules"):
        AgentwisePolicy([])
    with pytest.raises(ConfigError, match="non-empty sequence of tensordict modules"):
        AgentwisePolicy([torch.nn.Linear(2, 2)])
    explore = TensorDictSequential(actors[1], make_egreedy_module(actors[1]))
    lonely = TensorDictSequential(actors[0].module[0])  # writes action_value only
    with pytest.raises(ConfigError, match="agent 1's module writes"):
        AgentwisePolicy([lonely, explore])
    with pytest.raises(ConfigError, match="3 modules but the group 'agents' has batch \\[2, 2\\]"):
        AgentwisePolicy([*actors, actors[0]])(env.reset())
    td = env.reset()
    batch = td.clone().set("next", td.clone())
    with pytest.raises(ConfigError, match="agent=2 must be an agent index in 0..1"):
        agent_transitions(batch, 2)
    with pytest.raises(ConfigError, match="needs the agent group 'agents' at the root and in 'next'"):
        agent_transitions(TensorDict({"x": torch.zeros(2)}, [2]), 0)
