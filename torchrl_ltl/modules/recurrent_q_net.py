"""RecurrentQNet: the dual-LSTM's reading of each step, a memory LSTM carried across steps, then Q-values."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Unbounded
from torchrl.envs import TensorDictPrimer
from torchrl.modules import LSTMModule

from ._checks import positive_int, q_head
from .dual_lstm import DualLSTMQNet
from .feature_lookup import FeatureLookup

__all__ = ["MEMORY_KEYS", "RecurrentQNet", "memory_primer"]

MEMORY_KEYS: tuple[str, str] = ("recurrent_state_h", "recurrent_state_c")
"""Where the memory LSTM's hidden and cell states ``[*B, layers, hidden]`` live in the tensordict."""

_STEP_KEY = "step_features"
_MEMORY_OUT_KEY = "memory_features"


def memory_primer(memory_layers: int, memory_hidden: int) -> TensorDictPrimer:
    """The env transform that declares and zero-fills :data:`MEMORY_KEYS` at every reset (with ``InitTracker``).

    The same primer as ``LSTMModule.make_tensordict_primer()`` of a :class:`RecurrentQNet` of these sizes,
    built without the network, so that an env can be made before (or apart from) it.

    Examples:
        >>> primer = memory_primer(1, 16)
        >>> sorted(primer.primers.keys()), primer.primers["recurrent_state_h"].shape
        (['recurrent_state_c', 'recurrent_state_h'], torch.Size([1, 16]))
    """
    owner = "memory_primer"
    shape = (positive_int("memory_layers", memory_layers, owner), positive_int("memory_hidden", memory_hidden, owner))
    return TensorDictPrimer({key: Unbounded(shape=shape) for key in MEMORY_KEYS}, expand_specs=True)


class RecurrentQNet(TensorDictSequential):
    """Q-values from everything seen since the episode began: a memory LSTM whose state is carried across steps.

    Three modules in a row:

    - ``step``: a :class:`DualLSTMQNet` with ``step_features`` outputs reads the step's observation window and
      history, as the paper's network does, into ``"step_features"``;
    - ``memory``: a TorchRL :class:`~torchrl.modules.LSTMModule` over the steps, its state carried in
      :data:`MEMORY_KEYS` and restarted from zeros where ``"is_init"`` is True (the first step of an episode);
    - ``head``: a ReLU MLP ``mlp_cells`` with a linear output of ``num_actions`` values, written to
      ``action_value_key``.

    One step per call while acting (collectors, evaluation): the state is read from the tensordict and the
    next one written under ``("next", ...)``. Sequences while learning (``with
    torchrl.modules.set_recurrent_mode(True)``): the tensordict's last batch dim is time, the stored state of
    its first step starts the memory, and ``"is_init"`` restarts it inside the sequence. The env needs
    :class:`~torchrl.envs.InitTracker` and :meth:`make_tensordict_primer` (or :func:`memory_primer`).

    Args:
        feature_dim (int): F, features per observation.
        num_actions (int): number of Q-values, ``A + E``.
        history_vocab (int): history ids: ``ldgba.num_states`` (q) or ``2 ** len(aps)`` (labels).

    Keyword Args:
        in_keys (sequence of NestedKey): the window and history keys. Defaults to
            ``("observation_window", "q_history")``.
        action_value_key (NestedKey): where the Q-values go. Defaults to ``"action_value"``.
        observation_features (torch.Tensor, optional): the world's feature table ``[O, F]`` when the window
            holds observation ids (:class:`FeatureLookup`).
        window_length, history_length (int, optional): if given, inputs of another length are rejected.
        step_features (int): width of each step's reading, the memory's input. Defaults to 32.
        memory_hidden (int): width of the memory LSTM. Defaults to 64.
        memory_layers (int): layers of the memory LSTM. Defaults to 1.
        mlp_cells (sequence of int): hidden widths of the head. Defaults to ``(32,)``.
        observation_hidden, history_hidden, history_encoding, embedding_dim, pad_value: the step reader's
            (:class:`DualLSTMQNet`).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> net = RecurrentQNet(feature_dim=3, num_actions=4, history_vocab=2, memory_hidden=8)
        >>> td = TensorDict({"observation_window": torch.rand(2, 5, 3), "q_history": torch.zeros(2, 3).long(),
        ...                  "is_init": torch.ones(2, 1, dtype=torch.bool)}, [2])
        >>> out = net(td)
        >>> out["action_value"].shape, out["next", "recurrent_state_h"].shape
        (torch.Size([2, 4]), torch.Size([2, 1, 8]))
    """

    def __init__(
        self,
        feature_dim: int,
        num_actions: int,
        history_vocab: int,
        *,
        in_keys: Sequence[NestedKey] = ("observation_window", "q_history"),
        action_value_key: NestedKey = "action_value",
        observation_features: torch.Tensor | None = None,
        window_length: int | None = None,
        history_length: int | None = None,
        step_features: int = 32,
        memory_hidden: int = 64,
        memory_layers: int = 1,
        mlp_cells: Sequence[int] = (32,),
        observation_hidden: int = 20,
        history_hidden: int = 8,
        history_encoding: Literal["one_hot", "embedding"] = "one_hot",
        embedding_dim: int | None = None,
        pad_value: int = -1,
    ) -> None:
        owner = type(self).__name__
        reader: nn.Module = DualLSTMQNet(
            feature_dim,
            positive_int("step_features", step_features, owner),
            history_vocab,
            window_length=window_length,
            history_length=history_length,
            observation_hidden=observation_hidden,
            history_hidden=history_hidden,
            history_encoding=history_encoding,
            embedding_dim=embedding_dim,
            pad_value=pad_value,
            mlp_cells=(),
        )
        if observation_features is not None:
            reader = FeatureLookup(observation_features, reader)
        step = TensorDictModule(reader, in_keys=list(in_keys), out_keys=[_STEP_KEY])
        memory = LSTMModule(
            input_size=step_features,
            hidden_size=positive_int("memory_hidden", memory_hidden, owner),
            num_layers=positive_int("memory_layers", memory_layers, owner),
            in_keys=[_STEP_KEY, *MEMORY_KEYS],
            out_keys=[_MEMORY_OUT_KEY, *(("next", key) for key in MEMORY_KEYS)],
        )
        head = TensorDictModule(
            nn.Sequential(nn.ReLU(), q_head(memory_hidden, num_actions, mlp_cells, nn.ReLU, owner)),
            in_keys=[_MEMORY_OUT_KEY],
            out_keys=[action_value_key],
        )
        super().__init__(step, memory, head)
        self.memory_layers, self.memory_hidden = memory_layers, memory_hidden

    def make_tensordict_primer(self) -> TensorDictPrimer:
        """The env transform for this network's memory state (see :func:`memory_primer`)."""
        return memory_primer(self.memory_layers, self.memory_hidden)
