"""A penalty on the learner's targets for entering the rejecting sink (the env's reward stays the task's)."""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from ..errors import ConfigError

__all__ = ["SinkPenalty"]


class SinkPenalty(Transform):
    """Subtracts ``γ^(k-1) × penalty`` from the reward of sampled transitions that end terminated.

    In the product envs an episode terminates only where the automaton enters its rejecting sink (the
    violation of a safety part such as ``G !S``; time limits truncate): the task's reward is then 0 forever,
    which a learner whose values are all near 0 early in training can hardly tell from going on, so greedy
    policies walk into the sink. The penalty makes the loss of the future explicit. It is not potential-based:
    the learner's optimum trades ``penalty`` against the task's reward (a larger penalty, more caution near
    the sink). ``k`` is ``"steps_to_next_obs"`` of n-step returns (the sink is entered on the last of the
    ``k`` steps; 1 without). A replay-buffer transform: the env, the evaluations and every reported return keep
    the task's reward.

    Args:
        penalty: subtracted on entering the sink (> 0).
        gamma: the learner's discount.
        reward_key, terminated_key, steps_key: tensordict keys.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> penalty = SinkPenalty(10.0, gamma=0.5)
        >>> ended = torch.tensor([[False], [True], [True]])
        >>> td = TensorDict({"next": {"reward": torch.ones(3, 1), "terminated": ended},
        ...                  "steps_to_next_obs": torch.tensor([[1], [1], [3]])}, [3])
        >>> penalty(td)["next", "reward"].squeeze(-1).tolist()  # 1, then 1 - 10, then 1 - 0.25 * 10
        [1.0, -9.0, -1.5]
    """

    def __init__(
        self,
        penalty: float,
        gamma: float,
        *,
        reward_key: NestedKey = ("next", "reward"),
        terminated_key: NestedKey = ("next", "terminated"),
        steps_key: NestedKey = "steps_to_next_obs",
    ) -> None:
        if isinstance(penalty, bool) or not isinstance(penalty, (int, float)) or not penalty > 0:
            raise ConfigError(f"SinkPenalty: penalty must be a number > 0, got {penalty!r}; 0 means no penalty.")
        super().__init__(in_keys=[terminated_key], out_keys=[reward_key])
        self.penalty, self.gamma = float(penalty), float(gamma)
        self.reward_key, self.terminated_key, self.steps_key = reward_key, terminated_key, steps_key

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        reward = tensordict.get(self.reward_key)
        terminated = tensordict.get(self.terminated_key).reshape(reward.shape)
        steps = tensordict.get(self.steps_key, None)
        discount = 1.0 if steps is None else self.gamma ** (steps.reshape(reward.shape).to(reward.dtype) - 1)
        tensordict.set(self.reward_key, reward - (self.penalty * discount) * terminated.to(reward.dtype))
        return tensordict

    def __repr__(self) -> str:
        return f"{type(self).__name__}(penalty={self.penalty}, gamma={self.gamma})"
