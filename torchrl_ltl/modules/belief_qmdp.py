"""QMDP on a learned belief: the fully observable product's Q-values averaged over the agent's belief."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ..automata import extended_state
from ..errors import ShapeError
from ._checks import positive_int, q_head
from .dual_lstm import DualLSTMQNet
from .feature_lookup import FeatureLookup

__all__ = ["StateQNet", "BeliefQMDPNet", "make_belief_qmdp_net"]


class StateQNet(nn.Module):
    """Q-values of the fully observable product: (world state, automaton state, visited sets) -> ``[A + E]``.

    Each product state ``(s, z)``, ``z = q * num_visited + visited``, is embedded (one row per pair) and read by
    a ReLU MLP with a linear output. It is learned by DQN from the privileged world state of replayed
    transitions (:class:`~torchrl_ltl.training.DQNLearner` with a :class:`BeliefQMDPNet` actor); the agent
    never acts on it directly.

    Args:
        num_states (int): the world's states (``model.num_states``).
        num_q (int): the automaton's states.
        num_actions (int): ``A + E``.

    Keyword Args:
        num_visited (int): ``2 ** num_sets`` in frontier mode (the visited-sets bitmask), else 1. Defaults to 1.
        embedding_dim (int): width of each product state's embedding. Defaults to 32.
        mlp_cells (sequence of int): hidden widths of the MLP. Defaults to ``(64,)``.

    Examples:
        >>> import torch
        >>> net = StateQNet(16, 2, 4, num_visited=4)
        >>> net(torch.tensor([0, 15]), torch.tensor([0, 1]), torch.tensor([3, 0])).shape
        torch.Size([2, 4])
        >>> net.every_state(torch.tensor([0, 1]), torch.tensor([3, 0])).shape  # [B, num_states, A + E]
        torch.Size([2, 16, 4])
    """

    def __init__(
        self,
        num_states: int,
        num_q: int,
        num_actions: int,
        *,
        num_visited: int = 1,
        embedding_dim: int = 32,
        mlp_cells: Sequence[int] = (64,),
    ) -> None:
        super().__init__()
        owner = type(self).__name__
        self.num_states = positive_int("num_states", num_states, owner)
        self.num_visited = positive_int("num_visited", num_visited, owner)
        self.num_z = positive_int("num_q", num_q, owner) * self.num_visited
        self.embedding = nn.Embedding(self.num_states * self.num_z, positive_int("embedding_dim", embedding_dim, owner))
        self.head = q_head(embedding_dim, positive_int("num_actions", num_actions, owner), mlp_cells, nn.ReLU, owner)

    def forward(self, state: torch.Tensor, q: torch.Tensor, visited: torch.Tensor | None = None) -> torch.Tensor:
        z = extended_state(q, visited, self.num_visited)
        if state.shape != z.shape:
            raise ShapeError(
                f"{type(self).__name__}: the state {tuple(state.shape)} and the automaton state {tuple(z.shape)} "
                "must have the same shape."
            )
        return self.head(self.embedding(state * self.num_z + z))

    def every_state(self, q: torch.Tensor, visited: torch.Tensor | None = None) -> torch.Tensor:
        """``[*B, num_states, A + E]``: the Q-values of every world state with the automaton state ``(q, visited)``."""
        z = extended_state(q, visited, self.num_visited)
        states = torch.arange(self.num_states, device=z.device) * self.num_z
        return self.head(self.embedding(z.unsqueeze(-1) + states))


class BeliefQMDPNet(nn.Module):
    """Q-values of what the agent perceives: ``Q(o, q) = sum_s b(s | o) Q*(s, q)`` (QMDP on a learned belief).

    The belief ``b(s | window, history)`` is a softmax over the world's states from a dual-LSTM network with
    ``num_states`` outputs (``belief``: its logits), learned by cross-entropy against the privileged world state
    of replayed steps, whose best prediction is the posterior that the window and history allow; ``Q*`` is the
    fully observable product's :class:`StateQNet`, learned by DQN from the same privileged states. Acting needs
    only the window, the history and the automaton state. Averaging ``Q*`` over the belief prices a small chance
    of standing next to the trap into every move (a 10 % belief on the cell left of S costs a step right
    10 % of the episode's value), which a Q-network fitted to returns alone may average away; like every QMDP
    policy it never moves only to find out where it is. Exact where the env's ``"state"`` is its whole world
    state (static labels); with dynamic labels ``Q*`` ignores the hidden label state.

    Args:
        belief (nn.Module): ``(window, history) -> [*B, num_states]`` logits (a
            :class:`~torchrl_ltl.modules.DualLSTMQNet` with ``num_actions=num_states``, alone or in
            :class:`~torchrl_ltl.modules.FeatureLookup`).
        state_q (StateQNet): the fully observable Q-network.

    Examples:
        >>> import torch
        >>> from torchrl_ltl.modules import DualLSTMQNet
        >>> net = BeliefQMDPNet(DualLSTMQNet(20, 16, 3, mlp_cells=()), StateQNet(16, 3, 4))
        >>> window, history = torch.zeros(8, 5, 20), torch.tensor([[-1, -1, 0]]).expand(8, 3)
        >>> net(window, history, torch.zeros(8, dtype=torch.long)).shape
        torch.Size([8, 4])
        >>> net.belief(window, history).softmax(-1).sum(-1).allclose(torch.ones(8))
        True
    """

    def __init__(self, belief: nn.Module, state_q: StateQNet) -> None:
        super().__init__()
        self.belief, self.state_q = belief, state_q

    @property
    def num_states(self) -> int:
        return self.state_q.num_states

    def forward(
        self,
        observation_window: torch.Tensor,
        history: torch.Tensor,
        q: torch.Tensor,
        visited: torch.Tensor | None = None,
    ) -> torch.Tensor:
        logits = self.belief(observation_window, history)
        if logits.shape[-1] != self.num_states:
            raise ShapeError(
                f"{type(self).__name__}: the belief network gives {logits.shape[-1]} logits for "
                f"{self.num_states} world states; build it with num_actions=num_states."
            )
        values = self.state_q.every_state(q, visited)  # [*B, S, A + E]
        return (logits.softmax(-1).unsqueeze(-1) * values).sum(-2)


def make_belief_qmdp_net(
    feature_dim: int,
    num_actions: int,
    history_vocab: int,
    *,
    num_states: int,
    num_q: int,
    num_visited: int = 1,
    belief_cells: Sequence[int] = (),
    embedding_dim: int | None = None,
    state_cells: Sequence[int] | None = None,
    observation_features: torch.Tensor | None = None,
    **belief_kwargs,
) -> BeliefQMDPNet:
    """A :class:`BeliefQMDPNet`: a :class:`~torchrl_ltl.modules.DualLSTMQNet` belief and a :class:`StateQNet`.

    Args:
        feature_dim (int): F, features per observation (the table's with ``observation_features``).
        num_actions (int): ``A + E``.
        history_vocab (int): the history's ids (``ldgba.num_states`` for a q history).

    Keyword Args:
        num_states (int): the world's states; num_q (int): the automaton's; num_visited (int): 1, or
            ``2 ** num_sets`` in frontier mode.
        belief_cells (sequence of int): hidden widths of the belief's MLP on the two LSTMs' states; ``()``
            (default): linear.
        embedding_dim, state_cells: :class:`StateQNet`'s ``embedding_dim`` and ``mlp_cells`` (its defaults when None).
        observation_features (torch.Tensor, optional): the feature table of a window of observation ids
            (:class:`~torchrl_ltl.modules.FeatureLookup`).
        **belief_kwargs: the belief's other :class:`~torchrl_ltl.modules.DualLSTMQNet` sizes (``observation_hidden``,
            ``history_hidden``, ``history_encoding``, ``window_length``, ``history_length``, ``pad_value``).

    Examples:
        >>> net = make_belief_qmdp_net(20, 4, 3, num_states=16, num_q=3, observation_hidden=64)
        >>> net.belief.observation_lstm.hidden_size, net.state_q.num_states
        (64, 16)
    """
    belief = DualLSTMQNet(feature_dim, num_states, history_vocab, mlp_cells=belief_cells, **belief_kwargs)
    if observation_features is not None:
        belief = FeatureLookup(observation_features, belief)
    sizes = {"embedding_dim": embedding_dim, "mlp_cells": state_cells}
    state_q = StateQNet(num_states, num_q, num_actions, num_visited=num_visited,
                        **{name: value for name, value in sizes.items() if value is not None})  # fmt: skip
    return BeliefQMDPNet(belief, state_q)
