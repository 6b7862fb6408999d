"""One DQN learner: TorchRL's DQNLoss with its delayed target network, the target updater and Adam."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.modules import LSTMModule, QValueActor, set_recurrent_mode
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate, ValueEstimators

from ..errors import ConfigError
from ..modules import PRIVILEGED_KEYS, BeliefQMDPNet, make_state_q_actor
from .configs import LossConfig, OptimConfig
from .state_prediction import StatePrediction

__all__ = ["DQNLearner"]


class DQNLearner:
    """A Q-network's loss, target network, target updater and optimiser, updated from replay samples.

    Args:
        actor: the Q-value actor to train (its parameters are the loss's online network).
        loss: the ``loss.*`` config (``gamma`` must be resolved: a number).
        optim: the ``optim.*`` config.
        select: the part of a replay sample this learner reads (one agent's slice in the warehouse);
            the whole sample by default.
        num_states: the world's number of states, for ``loss.state_prediction`` (its state head's classes).

    An actor with a memory carried across steps (:class:`~torchrl_ltl.modules.RecurrentQNet`) learns from
    ``[batch, time]`` sequences, run in TorchRL's recurrent mode; the loss leaves out the first
    ``loss.burn_in`` steps of each, which only warm up the memory from its stored state; with ``loss.lmbda``
    its targets are TD(λ) returns along each sequence instead of one-step ones. A
    :class:`~torchrl_ltl.modules.BeliefQMDPNet` actor (``"belief_qmdp"``) learns in two parts from each sample:
    its fully observable Q-network by DQN on the privileged ``"state"``
    (:func:`~torchrl_ltl.modules.make_state_q_actor`; the target network, the updates and ``loss.*`` apply to it),
    its belief by cross-entropy against that state.

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl_ltl.envs import make_product_env, paper_gridworld
        >>> from torchrl_ltl.modules import make_q_actor
        >>> from torchrl_ltl.training import LossConfig, OptimConfig
        >>> env = make_product_env(paper_gridworld("task"), "GF(a & F b) & G !c", num_envs=8, seed=0)
        >>> actor = make_q_actor("dual_lstm", env)
        >>> learner = DQNLearner(actor, LossConfig(gamma=0.99), OptimConfig())
        >>> batch = env.rollout(4, actor, break_when_any_done=False).reshape(-1)
        >>> loss = learner.update(batch)
        >>> loss.shape, learner.updates
        (torch.Size([]), 1)
    """

    def __init__(
        self,
        actor: QValueActor,
        loss: LossConfig,
        optim: OptimConfig,
        *,
        select: Callable[[TensorDictBase], TensorDictBase] | None = None,
        num_states: int | None = None,
    ) -> None:
        self.recurrent = any(isinstance(module, LSTMModule) for module in actor.modules())
        self.belief, self.belief_keys = None, []
        net = getattr(actor.module[0], "module", None)
        if isinstance(net, BeliefQMDPNet):
            self.belief, self.belief_keys = net, list(actor.module[0].in_keys[:2])  # window, history
            actor = make_state_q_actor(actor)  # DQN on Q*(s, z); the actor acts on its belief average
        self.state_weight, self.state_prediction = loss.state_prediction, None
        if self.state_weight:
            if num_states is None:
                raise ConfigError(
                    f"loss.state_prediction={self.state_weight} needs the world's number of states: pass "
                    "DQNLearner(..., num_states=model.num_states)."
                )
            # StatePrediction refuses the networks without a representation (the recurrent one, the baselines).
            self.state_prediction = StatePrediction(actor, num_states)
        self.burn_in, self.action_gap = loss.burn_in, loss.action_gap
        if self.action_gap and self.recurrent:
            raise ConfigError(
                f"loss.action_gap={loss.action_gap} with a recurrent actor: advantage learning reads the target "
                "network at single transitions; use loss.action_gap=0 with network.kind=recurrent."
            )
        self.loss = DQNLoss(actor, loss_function=str(loss.loss_function), delay_value=True, double_dqn=loss.double_dqn,
                            reduction="none" if self.recurrent else "mean")  # fmt: skip
        if loss.lmbda is None:
            self.loss.make_value_estimator(gamma=loss.gamma)
        elif not self.recurrent:
            raise ConfigError(
                f"loss.lmbda={loss.lmbda}: TD(λ) targets run along replayed sequences, which only a recurrent actor "
                "(network.kind=recurrent) learns from; drop loss.lmbda, or use loss.n_steps for multi-step returns."
            )
        else:
            self.loss.make_value_estimator(ValueEstimators.TDLambda, gamma=loss.gamma, lmbda=loss.lmbda)
        if loss.target_update == "hard":
            self.target_updater = HardUpdate(self.loss, value_network_update_interval=loss.hard_update_interval)
        else:
            self.target_updater = SoftUpdate(self.loss, tau=loss.tau)
        self.optimizer = torch.optim.Adam(self._parameters(), lr=optim.lr)
        self.optim, self.max_grad_norm = optim, optim.max_grad_norm
        self.select = select
        self.updates = 0

    def update(self, sample: TensorDictBase) -> torch.Tensor:
        """One gradient step on ``sample`` (then the target update); returns the detached loss."""
        loss = self.loss_of(sample)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(self._parameters(), self.max_grad_norm)
        self.optimizer.step()
        self.target_updater.step()
        self.updates += 1
        return loss.detach()

    def _parameters(self) -> list[torch.nn.Parameter]:
        head = [] if self.state_prediction is None else list(self.state_prediction.parameters())
        belief = [] if self.belief is None else list(self.belief.belief.parameters())
        return [*self.loss.parameters(), *head, *belief]

    def follow_schedule(self, frames: int, total_frames: int) -> float:
        """Set the learning rate of ``optim.lr_end``'s schedule after ``frames`` of ``total_frames``; returns it."""
        lr = self.optim.learning_rate(frames, total_frames)
        self._set_learning_rate(lr)
        return lr

    def _set_learning_rate(self, lr: float) -> None:
        for group in self.optimizer.param_groups:
            group["lr"] = lr

    def loss_of(self, sample: TensorDictBase) -> torch.Tensor:
        """The scalar loss of ``sample`` (sequences: in recurrent mode, the burn-in steps left out)."""
        sample = sample if self.select is None else self.select(sample)
        if self.action_gap:
            sample = self._advantage_learning(sample)
        if not self.recurrent:
            belief = 0.0 if self.belief is None else self._belief_loss(sample)  # first: it checks for the state
            loss = self.loss(sample)["loss"] + belief
            if self.state_prediction is not None:
                loss = loss + self.state_weight * self.state_prediction(sample)
            return loss
        with set_recurrent_mode(True):
            return self.loss(sample)["loss"][..., self.burn_in :].mean()

    def _belief_loss(self, sample: TensorDictBase) -> torch.Tensor:
        """Cross-entropy of the sample's world states under the belief network (its best: the posterior)."""
        state = sample.get(PRIVILEGED_KEYS["state"], None)
        if state is None:
            raise ConfigError(
                "network.kind=belief_qmdp learns from the world's state: store 'state' and ('next', 'state') in the "
                "replay buffer (DQNConfig.privileged_keys())."
            )
        logits = self.belief.belief(*(sample.get(key) for key in self.belief_keys))
        return torch.nn.functional.cross_entropy(logits.reshape(-1, self.belief.num_states), state.reshape(-1))

    @torch.no_grad()
    def _advantage_learning(self, sample: TensorDictBase) -> TensorDictBase:
        """``sample`` with its rewards lowered by ``action_gap × (V(s) - Q(s, a))`` of the target network.

        The n-step return ``R + γⁿ max Q(s')`` then targets ``Q(s, a) - α (V(s) - Q(s, a))``: one more forward
        pass of the target network, at the first state (whose masked values make ``V`` the best allowed one).
        """
        network, keys = self.loss.value_network, self.loss.tensor_keys
        state = sample.select(*network.in_keys).clone(False)
        with self.loss.target_value_network_params.to_module(network):
            values = network(state).get(keys.action_value)
        action = sample.get(keys.action)
        if action.shape == values.shape:  # one-hot actions
            chosen = (values * action).sum(-1)
        else:
            chosen = values.gather(-1, action.unsqueeze(-1)).squeeze(-1)
        gap = values.max(-1).values - chosen
        reward = sample.get(("next", keys.reward))
        return sample.clone(False).set(("next", keys.reward), reward - self.action_gap * gap.reshape(reward.shape))

    def state_dict(self) -> dict[str, Any]:
        """Online and target networks, optimiser, target-update counter, update count (the state head, the belief)."""
        head = {} if self.state_prediction is None else {"state_head": self.state_prediction.state_dict()}
        belief = {} if self.belief is None else {"belief": self.belief.belief.state_dict()}
        return {
            **head,
            **belief,
            "loss": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "target_counter": getattr(self.target_updater, "counter", 0),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`; the configured learning rate applies from here on (it may have changed)."""
        self.loss.load_state_dict(state["loss"])
        if self.state_prediction is not None and "state_head" in state:  # absent: turned on at a resume
            self.state_prediction.load_state_dict(state["state_head"])
        if self.belief is not None:
            self.belief.belief.load_state_dict(state["belief"])
        self.optimizer.load_state_dict(state["optimizer"])
        self._set_learning_rate(self.optim.lr)
        if isinstance(self.target_updater, HardUpdate):
            self.target_updater.counter = state["target_counter"]
        self.updates = state["updates"]


class LearnerGroup:
    """Several learners checkpointed as one component (``state_dict`` is a list)."""

    def __init__(self, learners: list[DQNLearner]) -> None:
        self.learners = learners

    def state_dict(self) -> dict[str, Any]:
        return {"learners": [learner.state_dict() for learner in self.learners]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for learner, saved in zip(self.learners, state["learners"], strict=True):
            learner.load_state_dict(saved)
