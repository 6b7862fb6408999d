"""The paper's multi-agent Q-network: the dual LSTM plus a third LSTM over the partner's q history."""

from __future__ import annotations

import torch
from torch import nn

from ._checks import positive_int, q_head
from .dual_lstm import DualLSTMQNet
from .history_encoder import HistoryEncoder

__all__ = ["MessageDualLSTMQNet"]


class MessageDualLSTMQNet(DualLSTMQNet):
    """Q-values from an observation window, the agent's own q history and the message: its partner's.

    The paper's warehouse network ("the input consists of the observation sequence, the q state sequence,
    and the q state sequence from the other agent"): :class:`DualLSTMQNet` with a third LSTM. The
    partner's history ``[*B, k]`` has its own encoder (same encoding and padding id as the own history)
    and its own ``nn.LSTM(., partner_hidden)``; the three last hidden states are concatenated before the
    MLP. A separate LSTM rather than the two histories stacked as channels of one: each FIFO appends on
    its own agent's changes, so slot ``i`` of one is not the same moment as slot ``i`` of the other.

    Parameters with ``feature_dim=16, num_actions=5, history_vocab=2`` (the warehouse automaton, one-hot
    width 3): 3,040 (observation LSTM) + 416 (own history LSTM) + 416 (partner LSTM) + 1,797 (MLP) = 5,669.

    Args:
        feature_dim, num_actions, history_vocab: see :class:`DualLSTMQNet`.

    Keyword Args:
        partner_vocab (int, optional): ids of the partner's history; default ``history_vocab`` (one task).
        partner_hidden (int, optional): width of the partner LSTM; default ``history_hidden``.
        **kwargs: the keyword arguments of :class:`DualLSTMQNet` (``window_length``, ``history_length``
            also bound the partner's history, ``history_encoding``, ``mlp_cells`` ...).

    Examples:
        >>> import torch
        >>> net = MessageDualLSTMQNet(feature_dim=16, num_actions=5, history_vocab=2)
        >>> sum(p.numel() for p in net.parameters())
        5669
        >>> window = torch.zeros(8, 2, 5, 16)          # [N, agents, j + 1, F]
        >>> own = torch.tensor([-1, 0, 1]).expand(8, 2, 3)
        >>> net(window, own, own.flip(1)).shape
        torch.Size([8, 2, 5])
    """

    def __init__(
        self,
        feature_dim: int,
        num_actions: int,
        history_vocab: int,
        *,
        partner_vocab: int | None = None,
        partner_hidden: int | None = None,
        **kwargs,
    ) -> None:
        super().__init__(feature_dim, num_actions, history_vocab, **kwargs)
        owner = type(self).__name__
        own = self.history_encoder
        vocab = history_vocab if partner_vocab is None else positive_int("partner_vocab", partner_vocab, owner)
        self.partner_encoder = HistoryEncoder(
            vocab,
            encoding=own.encoding,
            embedding_dim=None if own.embedding is None else own.out_features,
            pad_value=own.pad_value,
        )
        hidden = self.history_lstm.hidden_size if partner_hidden is None else partner_hidden
        self.partner_lstm = nn.LSTM(
            self.partner_encoder.out_features, positive_int("partner_hidden", hidden, owner), batch_first=True
        )
        # The dual network's head, widened to read the partner's features too.
        head = self.head
        in_features = self.observation_lstm.hidden_size + self.history_lstm.hidden_size + hidden
        self.head = q_head(in_features, num_actions, head.num_cells, head.activation_class, owner)

    @property
    def representation_dim(self) -> int:
        """Width of :meth:`representation`: the three LSTMs' hidden sizes together."""
        return super().representation_dim + self.partner_lstm.hidden_size

    def forward(
        self, observation_window: torch.Tensor, history: torch.Tensor, partner_history: torch.Tensor
    ) -> torch.Tensor:
        return self.head(self.representation(observation_window, history, partner_history))

    def representation(
        self, observation_window: torch.Tensor, history: torch.Tensor, partner_history: torch.Tensor
    ) -> torch.Tensor:
        """``[*B, representation_dim]``: the three LSTMs' last hidden states, what the Q head reads."""
        batch_shape, h_obs = self._observation_features(observation_window)
        h_own = self._history_features(history, batch_shape, self.history_encoder, self.history_lstm)
        h_partner = self._history_features(
            partner_history, batch_shape, self.partner_encoder, self.partner_lstm, "partner history"
        )
        return torch.cat([h_obs, h_own, h_partner], dim=-1).reshape(*batch_shape, self.representation_dim)
