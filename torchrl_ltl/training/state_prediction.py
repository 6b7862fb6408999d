"""An auxiliary loss for the window network: predict the world state from what the Q head reads."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torch import nn
from torchrl.modules import QValueActor

from ..errors import ConfigError, ShapeError

__all__ = ["StatePrediction"]


class StatePrediction(nn.Module):
    """Cross-entropy of the true world state, predicted linearly from the Q-network's features.

    Under partial observation the Q head can only be as good as what the LSTMs keep of the window: where
    a rare percept (a wall seen once) is all that tells two cells apart, a network trained on the TD loss
    alone may average it away and act as if it were in the likelier cell. Asking the same features to
    predict the cell keeps such evidence in them; the best prediction is the belief over the states that
    the window allows. The state is privileged (the env's ``"state"``), read from replay samples only: the
    policy still acts on observations, moves and the automaton history.

    Args:
        actor: the Q-value actor whose network (its first module) has a ``representation`` method and
            ``representation_dim`` (:class:`~torchrl_ltl.modules.DualLSTMQNet`, alone or in ``FeatureLookup``).
        num_states: the world's number of states (the classes).

    Keyword Args:
        state_key (NestedKey): the state in each sample. Defaults to ``"state"``.

    Examples:
        >>> from torchrl_ltl.envs import make_product_env, paper_gridworld
        >>> from torchrl_ltl.modules import make_q_actor
        >>> model = paper_gridworld("task")
        >>> env = make_product_env(model, "GF(a & F b) & G !c", num_envs=8, seed=0)
        >>> predict = StatePrediction(make_q_actor("dual_lstm", env), model.num_states)
        >>> batch = env.rollout(4, break_when_any_done=False).reshape(-1)
        >>> predict(batch).shape
        torch.Size([])
    """

    def __init__(self, actor: QValueActor, num_states: int, *, state_key: NestedKey = "state") -> None:
        super().__init__()
        module = actor.module[0]
        net = getattr(module, "module", None)
        if not hasattr(net, "representation") or not hasattr(net, "representation_dim"):
            raise ConfigError(
                f"StatePrediction: the actor's network {type(net).__name__} exposes no representation for the state "
                "head; use network.kind=dual_lstm, or loss.state_prediction=0."
            )
        if not isinstance(num_states, int) or num_states < 2:
            raise ConfigError(f"StatePrediction: num_states must be an int >= 2, got {num_states!r}.")
        self.in_keys, self.state_key, self.num_states = list(module.in_keys), state_key, num_states
        self._net = [net]  # not a submodule: the Q-network's parameters belong to the DQN loss
        self.head = nn.Linear(net.representation_dim, num_states)

    def forward(self, sample: TensorDictBase) -> torch.Tensor:
        """The mean cross-entropy of ``sample``'s states (each sample's features at its first step)."""
        state = sample.get(self.state_key, None)
        if state is None:
            raise ConfigError(
                f"StatePrediction: the sample has no {self.state_key!r}; store the env's state in the replay buffer."
            )
        if state.dtype.is_floating_point or int(state.min()) < 0 or int(state.max()) >= self.num_states:
            raise ShapeError(
                f"StatePrediction: states must be ids in [0, {self.num_states}), got {state.dtype} values from "
                f"{state.min().item()} to {state.max().item()}; pass the world's num_states."
            )
        features = self._net[0].representation(*(sample.get(key) for key in self.in_keys))
        logits = self.head(features)
        return nn.functional.cross_entropy(logits.reshape(-1, self.num_states), state.reshape(-1))
