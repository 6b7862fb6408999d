"""The paper's Q-network: one LSTM over the observation window, one over the q / label history."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import torch
from torch import nn

from ..errors import ShapeError
from ._checks import flatten_window, positive_int, q_head
from .history_encoder import HistoryEncoder

__all__ = ["DualLSTMQNet"]


class DualLSTMQNet(nn.Module):
    """Q-values from an observation window and an automaton-state (or label) history.

    ``observation_window [*B, W, F]`` goes through ``nn.LSTM(F, observation_hidden)``; ``history [*B, k]``
    (integer ids, ``pad_value`` for empty slots) is one-hot encoded or embedded (:class:`HistoryEncoder`)
    and goes through ``nn.LSTM(., history_hidden)``. The two last hidden states are concatenated and fed
    to a ReLU MLP ``mlp_cells`` with a linear output of ``num_actions`` Q-values (the ε-jump actions
    included when the product env exposes them as actions).

    Time runs along dim -2 of the window and dim -1 of the history, oldest first, newest last (the order
    of :class:`~torchrl.envs.CatFrames`), so the last hidden state has read the newest entry last. Each
    call reads a whole window: no recurrent state is carried across env steps, hence no primers.

    Defaults follow the paper (LSTM(20) over the observations, Dense 32 -> Dense 16 -> Q); the history
    LSTM width 8 is ours (the authors' code uses the one-hot width). Unlike the authors' Keras code we use
    ReLU hidden layers and a linear output (their hidden layers are linear and their output is ReLU, which
    cannot represent negative values). PyTorch's LSTM carries two bias vectors per gate, Keras one.

    Parameters with the defaults, ``feature_dim=20, num_actions=4, history_vocab=3`` (Task 2's automaton,
    one-hot width 4): 3,360 (observation LSTM) + 448 (history LSTM) + 1,524 (MLP) = 5,332.

    Args:
        feature_dim (int): F, features per observation.
        num_actions (int): number of Q-values, ``A + E``.
        history_vocab (int): number of history ids: ``ldgba.num_states`` for a q history,
            ``2 ** len(aps)`` for a label history.

    Keyword Args:
        window_length (int, optional): if given, windows of another length are rejected.
        history_length (int, optional): if given, histories of another length are rejected.
        observation_hidden (int): width of the observation LSTM. Defaults to 20.
        history_hidden (int): width of the history LSTM. Defaults to 8.
        history_encoding (str): ``"one_hot"`` (default, as in the paper) or ``"embedding"``.
        embedding_dim (int, optional): embedding width for ``history_encoding="embedding"`` (default 4).
        pad_value (int): padding id of the history. Defaults to -1.
        mlp_cells (sequence of int): hidden widths of the MLP. Defaults to ``(32, 16)``.
        activation_class (type): activation of the MLP. Defaults to ``nn.ReLU``.

    Examples:
        >>> import torch
        >>> net = DualLSTMQNet(feature_dim=20, num_actions=4, history_vocab=3)
        >>> sum(p.numel() for p in net.parameters())
        5332
        >>> window = torch.zeros(8, 5, 20)  # [B, j + 1, F]
        >>> history = torch.tensor([[-1, -1, 0]]).expand(8, 3)  # [B, k], -1 = not yet filled
        >>> net(window, history).shape
        torch.Size([8, 4])
        >>> net(torch.zeros(5, 20), torch.tensor([0, 1, 0])).shape  # unbatched
        torch.Size([4])
    """

    def __init__(
        self,
        feature_dim: int,
        num_actions: int,
        history_vocab: int,
        *,
        window_length: int | None = None,
        history_length: int | None = None,
        observation_hidden: int = 20,
        history_hidden: int = 8,
        history_encoding: Literal["one_hot", "embedding"] = "one_hot",
        embedding_dim: int | None = None,
        pad_value: int = -1,
        mlp_cells: Sequence[int] = (32, 16),
        activation_class: type[nn.Module] = nn.ReLU,
    ) -> None:
        super().__init__()
        owner = type(self).__name__
        self.feature_dim = positive_int("feature_dim", feature_dim, owner)
        self.num_actions = positive_int("num_actions", num_actions, owner)
        self.window_length = None if window_length is None else positive_int("window_length", window_length, owner)
        self.history_length = None if history_length is None else positive_int("history_length", history_length, owner)
        positive_int("history_vocab", history_vocab, owner)
        self.history_encoder = HistoryEncoder(
            history_vocab, encoding=history_encoding, embedding_dim=embedding_dim, pad_value=pad_value
        )
        self.observation_lstm = nn.LSTM(
            feature_dim, positive_int("observation_hidden", observation_hidden, owner), batch_first=True
        )
        self.history_lstm = nn.LSTM(
            self.history_encoder.out_features, positive_int("history_hidden", history_hidden, owner), batch_first=True
        )
        self.head = q_head(observation_hidden + history_hidden, num_actions, mlp_cells, activation_class, owner)

    @property
    def representation_dim(self) -> int:
        """Width of :meth:`representation`: the two LSTMs' hidden sizes together."""
        return self.observation_lstm.hidden_size + self.history_lstm.hidden_size

    def forward(self, observation_window: torch.Tensor, history: torch.Tensor) -> torch.Tensor:
        return self.head(self.representation(observation_window, history))

    def representation(self, observation_window: torch.Tensor, history: torch.Tensor) -> torch.Tensor:
        """``[*B, representation_dim]``: the two LSTMs' last hidden states, what the Q head reads."""
        batch_shape, h_obs = self._observation_features(observation_window)
        h_hist = self._history_features(history, batch_shape, self.history_encoder, self.history_lstm)
        return torch.cat([h_obs, h_hist], dim=-1).reshape(*batch_shape, self.representation_dim)

    def _observation_features(self, observation_window: torch.Tensor) -> tuple[torch.Size, torch.Tensor]:
        """``(batch shape, last hidden state [prod(B), observation_hidden])`` of the observation LSTM."""
        batch_shape = observation_window.shape[:-2]
        window = flatten_window(observation_window, self.feature_dim, self.window_length, type(self).__name__)
        _, (h_obs, _) = self.observation_lstm(window)
        return batch_shape, h_obs[-1]

    def _history_features(
        self,
        history: torch.Tensor,
        batch_shape: torch.Size,
        encoder: HistoryEncoder,
        lstm: nn.LSTM,
        name: str = "history",
    ) -> torch.Tensor:
        """Checks a ``[*B, k]`` history and returns the last hidden state ``[prod(B), hidden]`` of ``lstm``."""
        owner = type(self).__name__
        if history.ndim < 1 or history.shape[:-1] != batch_shape or history.shape[-1] < 1:
            raise ShapeError(
                f"{owner}: the {name} must have shape [*batch, k] with k >= 1 and the batch dims of the "
                f"observation window {tuple(batch_shape)}, got {tuple(history.shape)}."
            )
        if self.history_length is not None and history.shape[-1] != self.history_length:
            raise ShapeError(
                f"{owner}: the {name} has length {history.shape[-1]} but the network was built with "
                f"history_length={self.history_length}."
            )
        _, (h_hist, _) = lstm(encoder(history.reshape(-1, history.shape[-1])))
        return h_hist[-1]
