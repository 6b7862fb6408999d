"""BeliefQMDPNet: the fully observable Q-values averaged over a learned belief; its Q*, learned by DQN on the state."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from torchrl_ltl.envs import make_product_env, office_model
from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import (
    BeliefQMDPNet,
    DualLSTMQNet,
    StateQNet,
    make_belief_qmdp_net,
    make_q_actor,
    make_q_net,
    make_state_q_actor,
)
from torchrl_ltl.training import DQNLearner, LossConfig, OptimConfig

TASK1 = "GF(Print & F(a | c)) & G !S"  # frontier: two acceptance sets, so a visited mask


def _office(num_envs: int = 8):
    model = office_model("one_direction", task="task1")
    env = make_product_env(model, TASK1, num_envs=num_envs, max_steps=30, previous_action=True, seed=0,
                           reward_mode="frontier")  # fmt: skip
    return model, env


def test_every_state_is_forward_at_each_state():
    torch.manual_seed(0)
    net = StateQNet(5, 3, 4, num_visited=2)
    q, visited = torch.tensor([0, 2, 1]), torch.tensor([1, 0, 1])
    table = net.every_state(q, visited)
    assert table.shape == (3, 5, 4)
    for s in range(5):
        torch.testing.assert_close(table[:, s], net(torch.full((3,), s), q, visited))


def test_values_are_the_belief_average_of_the_state_values():
    torch.manual_seed(0)
    net = make_belief_qmdp_net(6, 4, 3, num_states=5, num_q=3)
    window, history = torch.randn(7, 5, 6), torch.randint(-1, 3, (7, 3))
    q = torch.randint(0, 3, (7,))
    belief = net.belief(window, history).softmax(-1)
    expected = torch.einsum("bs,bsa->ba", belief, net.state_q.every_state(q))
    torch.testing.assert_close(net(window, history, q), expected)
    # A certain belief gives that state's values (QMDP with no doubt is the fully observable policy).
    with torch.no_grad():
        net.belief.head[-1].bias.copy_(torch.tensor([0.0, 0.0, 100.0, 0.0, 0.0]))
        net.belief.head[-1].weight.zero_()
    torch.testing.assert_close(net(window, history, q), net.state_q(torch.full((7,), 2), q))


def test_actor_reads_the_automaton_state_and_shares_its_state_network():
    model, env = _office()
    actor = make_q_actor("belief_qmdp", env, observation_hidden=16)
    assert actor.module[0].in_keys == ["observation_window", "q_history", "q", "visited"]
    net = actor.module[0].module
    # 2 automaton states x 2 ** 2 visited masks (two acceptance sets)
    assert net.state_q.num_states == model.num_states and net.state_q.num_z == 2 * 4
    state_actor = make_state_q_actor(actor)
    assert state_actor.module[0].in_keys == ["state", "q", "visited"]
    assert {id(p) for p in state_actor.parameters()} == {id(p) for p in net.state_q.parameters()}
    with torch.no_grad():
        td = env.rollout(6, actor, break_when_any_done=False)
    assert bool(td["action_mask"].gather(-1, td["action"].unsqueeze(-1)).all())  # masked actions never chosen


def test_refuses_what_it_cannot_build():
    _, env = _office()
    with pytest.raises(ConfigError, match=r"make_q_net\('belief_qmdp'\): its sizes come from the env's state"):
        make_q_net("belief_qmdp", feature_dim=4, num_actions=4, history_vocab=2)
    with pytest.raises(ConfigError, match=r"num_states=3 does not match the env's specs, which give 16"):
        make_q_actor("belief_qmdp", env, num_states=3)
    with pytest.raises(ConfigError, match=r"make_state_q_actor needs a make_q_actor\('belief_qmdp', \.\.\.\) actor"):
        make_state_q_actor(make_q_actor("dual_lstm", env))
    with pytest.raises(ConfigError, match=r"make_q_actor\('belief_qmdp'\): pass num_states"):
        make_q_actor("belief_qmdp", feature_dim=4, num_actions=4, history="q", history_vocab=2, history_length=3)
    net = BeliefQMDPNet(DualLSTMQNet(4, 7, 2, mlp_cells=()), StateQNet(5, 2, 4))
    with pytest.raises(Exception, match=r"gives 7 logits for 5 world states"):
        net(torch.zeros(3, 5, 4), torch.zeros(3, 2, dtype=torch.long), torch.zeros(3, dtype=torch.long))


def _transitions(env, actor, steps: int) -> TensorDict:
    with torch.no_grad():
        return env.rollout(steps, actor, break_when_any_done=False).reshape(-1)


def test_learner_fits_the_belief_and_the_state_values_and_checkpoints_both():
    torch.manual_seed(0)
    _, env = _office(num_envs=16)
    actor = make_q_actor("belief_qmdp", env, observation_hidden=16)
    learner = DQNLearner(actor, LossConfig(gamma=0.9), OptimConfig(lr=3e-3))
    batch = _transitions(env, actor, 30)
    belief = learner.belief.belief
    with torch.no_grad():
        first_ce = float(learner._belief_loss(batch))
    before = [p.detach().clone() for p in (*belief.parameters(), *learner.belief.state_q.parameters())]
    for _ in range(150):
        learner.update(batch)
    after = [*belief.parameters(), *learner.belief.state_q.parameters()]
    assert all(not torch.equal(b, a) for b, a in zip(before, after, strict=True))  # both parts learn
    # The fixed batch's states are learned far below the uniform belief's cross-entropy (log 16 = 2.77).
    with torch.no_grad():
        assert float(learner._belief_loss(batch)) < 0.5 * first_ce
    restored = DQNLearner(make_q_actor("belief_qmdp", env, observation_hidden=16), LossConfig(gamma=0.9), OptimConfig())
    restored.load_state_dict(learner.state_dict())
    inputs = [batch.get(key) for key in actor.module[0].in_keys]
    with torch.no_grad():  # the belief and the state values both come back
        torch.testing.assert_close(restored.belief(*inputs), learner.belief(*inputs))


def test_learner_without_the_state_in_its_sample_says_what_to_store():
    _, env = _office()
    actor = make_q_actor("belief_qmdp", env, observation_hidden=16)
    learner = DQNLearner(actor, LossConfig(gamma=0.9), OptimConfig())
    batch = _transitions(env, actor, 4).exclude("state")
    with pytest.raises(ConfigError, match=r"store 'state' and \('next', 'state'\) in the replay buffer"):
        learner.update(batch)
