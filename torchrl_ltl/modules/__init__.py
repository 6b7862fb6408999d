"""Q-networks (dual LSTM and the go-to-goal baselines) and builders of TorchRL Q-value actors.

Tensordict conventions (see ``DESIGN.md``): ``"observation_window"`` float ``[*B, j + 1, F]`` and
``"q_history"`` / ``"label_history"`` long ``[*B, k]``, oldest entry first, ``-1`` in the slots of a history
not yet filled; ``"action_mask"`` bool ``[*B, A + E]``; the networks write ``"action_value"`` ``[*B, A + E]``.
An env whose window holds observation ids (``"observation_index_window"`` long ``[*B, j + 1]``,
``make_product_env(..., window_of="observation_index")``) feeds the same networks through
:class:`FeatureLookup` (``make_q_actor(..., observation_features=model.features)``).
:class:`RecurrentQNet` also carries a memory across steps in ``"recurrent_state_h"`` / ``"recurrent_state_c"``
(:data:`MEMORY_KEYS`), restarted where ``"is_init"`` is True.
:class:`BeliefQMDPNet` (``"belief_qmdp"``) also reads ``"q"`` (and ``"visited"``); its fully observable Q-network
learns from the world's ``"state"`` of replayed transitions (:func:`make_state_q_actor`).
Multi-agent envs keep these per agent under ``"agents"`` (plus ``"partner_q_history"``, the message); one
actor per agent runs on its agent's slice (:func:`make_agent_q_actors`, :class:`AgentwisePolicy`,
:func:`agent_transitions`).
"""

from __future__ import annotations

from .baselines import CNNQNet, LSTMQNet, MLPQNet
from .belief_qmdp import BeliefQMDPNet, StateQNet, make_belief_qmdp_net
from .builders import (
    HISTORY_KEYS,
    HISTORY_READERS,
    PRIVILEGED_KEYS,
    Q_NET_KINDS,
    make_egreedy_module,
    make_q_actor,
    make_q_net,
    make_state_q_actor,
)
from .dual_lstm import DualLSTMQNet
from .feature_lookup import FeatureLookup
from .history_encoder import HISTORY_ENCODINGS, HistoryEncoder
from .message_q_net import MessageDualLSTMQNet
from .multiagent import AgentwisePolicy, agent_transitions, make_agent_q_actors
from .recurrent_q_net import MEMORY_KEYS, RecurrentQNet, memory_primer

__all__ = [
    "DualLSTMQNet",
    "FeatureLookup",
    "MessageDualLSTMQNet",
    "LSTMQNet",
    "CNNQNet",
    "MLPQNet",
    "HistoryEncoder",
    "HISTORY_ENCODINGS",
    "HISTORY_KEYS",
    "HISTORY_READERS",
    "MEMORY_KEYS",
    "RecurrentQNet",
    "BeliefQMDPNet",
    "StateQNet",
    "make_belief_qmdp_net",
    "PRIVILEGED_KEYS",
    "memory_primer",
    "Q_NET_KINDS",
    "make_q_net",
    "make_q_actor",
    "make_state_q_actor",
    "make_egreedy_module",
    "make_agent_q_actors",
    "AgentwisePolicy",
    "agent_transitions",
]
