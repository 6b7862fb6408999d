"""Fixtures shared by every test folder."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class MaskedRandomPolicy(TensorDictModuleBase):
    """Uniform over the allowed actions of each row (reads ``action_mask``)."""

    in_keys = ["action_mask"]
    out_keys = ["action"]

    def __init__(self, seed: int = 0) -> None:
        super().__init__()
        self.generator = torch.Generator().manual_seed(seed)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        mask = tensordict.get("action_mask")
        flat = mask.reshape(-1, mask.shape[-1]).float()
        action = torch.multinomial(flat, 1, generator=self.generator).reshape(mask.shape[:-1])
        tensordict.set("action", action)
        return tensordict


@pytest.fixture
def masked_random_policy():
    return MaskedRandomPolicy
