"""FeatureLookup: a Q-network fed by a window of observation ids, the features looked up from a fixed table."""

from __future__ import annotations

import torch
from torch import nn

from ..errors import ConfigError

__all__ = ["FeatureLookup"]


class FeatureLookup(nn.Module):
    """``net(features[ids], *rest)``: the window of observation ids ``[*B, W]`` becomes ``[*B, W, F]`` features.

    For envs whose window holds observation ids (``make_product_env(..., window_of="observation_index")``):
    the env and the replay buffer keep long ``[*B, W]`` windows, and the network still sees the features of
    each observation, ``features[id]``, as it would from a float window. The table is a non-persistent
    buffer (the world's constant, not a weight): it moves with the module and stays out of checkpoints.

    Args:
        features: the world's feature table ``[O, F]`` (``model.features``), one row per observation id.
        net: the Q-network, called with the looked-up window first and the other inputs after it.

    Examples:
        >>> import torch
        >>> from torchrl_ltl.modules import make_q_net
        >>> features = torch.eye(3)
        >>> net = FeatureLookup(features, make_q_net("lstm", feature_dim=3, num_actions=2))
        >>> ids = torch.tensor([[0, 1, 2], [2, 2, 2]])
        >>> torch.equal(net(ids), net.net(features[ids]))
        True
    """

    def __init__(self, features: torch.Tensor, net: nn.Module) -> None:
        super().__init__()
        if not isinstance(features, torch.Tensor) or features.dim() != 2 or not features.is_floating_point():
            got = f"{type(features).__name__}" if not isinstance(features, torch.Tensor) else f"{features.dtype} "
            got += f"{list(features.shape)}" if isinstance(features, torch.Tensor) else ""
            raise ConfigError(
                f"FeatureLookup: features must be a float [num_observations, F] table (model.features), got {got}."
            )
        self.register_buffer("features", features.detach().clone(), persistent=False)
        self.net = net

    def forward(self, ids: torch.Tensor, *rest: torch.Tensor) -> torch.Tensor:
        return self.net(self._window(ids), *rest)

    @property
    def representation_dim(self) -> int:
        """The wrapped network's ``representation_dim`` (an ``AttributeError`` where it has none)."""
        return self.net.representation_dim

    def representation(self, ids: torch.Tensor, *rest: torch.Tensor) -> torch.Tensor:
        """The wrapped network's ``representation`` of the looked-up window (what its Q head reads)."""
        return self.net.representation(self._window(ids), *rest)

    def _window(self, ids: torch.Tensor) -> torch.Tensor:
        return self.features.index_select(0, ids.reshape(-1)).view(*ids.shape, self.features.shape[1])
