"""n-step samples whose target state is terminal are marked terminated (TorchRL's MultiStepTransform does not)."""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

__all__ = ["TARGET_TERMINATED_KEY", "NStepTermination"]

TARGET_TERMINATED_KEY: NestedKey = ("next", "target_terminated")
"""A copy of each transition's ``("next", "terminated")`` stored as a plain entry, which MultiStepTransform moves."""


class NStepTermination(Transform):
    """ORs the terminated flag of an n-step sample's target transition into its ``terminated`` and ``done``.

    :class:`~torchrl.envs.MultiStepTransform` sums the rewards of up to ``n`` steps and moves every ``"next"``
    entry to the last transition of the window (cut at the episode's end), but leaves the done flags as they
    were ("left untouched", its docs say): the ``n - 1`` samples before a termination then have the terminal
    observation as their next state and ``terminated=False``, so the loss bootstraps from the value of the
    terminal observation (in the product envs, the rejecting sink), which no transition trains to 0. Stored
    beside the flags, :data:`TARGET_TERMINATED_KEY` is a plain ``"next"`` entry that the transform moves with
    the observations; this sample-time transform puts it back into the flags. Our own because TorchRL's
    transform has no option for it (checked in ``tests/training/test_n_step.py`` against the transitions).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> ended = torch.tensor([[False], [True]])
        >>> td = TensorDict({"next": {"terminated": torch.zeros(2, 1, dtype=torch.bool), "done": ended.clone(),
        ...                           "target_terminated": ended}}, [2])
        >>> NStepTermination()(td)["next", "terminated"].squeeze(-1).tolist()
        [False, True]
    """

    def __init__(
        self,
        *,
        target_key: NestedKey = TARGET_TERMINATED_KEY,
        terminated_key: NestedKey = ("next", "terminated"),
        done_key: NestedKey = ("next", "done"),
    ) -> None:
        super().__init__(in_keys=[target_key], out_keys=[terminated_key, done_key])
        self.target_key, self.terminated_key, self.done_key = target_key, terminated_key, done_key

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        target = tensordict.get(self.target_key)
        for key in (self.terminated_key, self.done_key):
            flag = tensordict.get(key)
            tensordict.set(key, flag | target.reshape(flag.shape))
        return tensordict
