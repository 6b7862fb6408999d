"""PartnerMessage: each agent receives its partner's entry of a per-agent key (the paper's q-state message)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Bounded, Composite
from torchrl.envs import Transform

from ..errors import ConfigError
from ._checks import group_of, require, spec_entry

__all__ = ["PartnerMessage"]


class PartnerMessage(Transform):
    """The message of the paper's warehouse: each agent receives its partner's automaton-state history.

    ``in_key`` lives in an agent group, ``("agents", "q_history")`` ``[N, 2, k]``, with the agent dim the
    group's last batch dim (TorchRL's multi-agent layout). ``out_key`` has the same shape and spec, and
    agent ``i``'s entry is agent ``partners[i]``'s entry of ``in_key`` (with two agents, by default, each
    gets the other's). The message is read at the same step: agent ``i`` at step ``t`` sees its partner's
    history after the partner's automaton read step ``t``'s label.

    The message is a function of ``in_key`` at the same step, recomputed at every reset (partial ones
    included) and every step, root and ``("next", ...)`` alike; it is an observation, not state. Wherever
    the histories are consistent (collectors' partial resets, replay buffers: ``("next", ...)`` of step
    ``t`` is the root of step ``t + 1``), the messages therefore are too. Put it after the history in a
    ``Compose``. Called offline, it (re)computes the messages of the root and of ``("next", ...)``.

    Args:
        in_key: the per-agent entry to pass on, inside an agent group.
        out_key: where each agent receives it, in the same group.
        partners: ``partners[i]`` is the agent whose entry agent ``i`` receives (never ``i`` itself);
            default ``(1, 0)``, which needs exactly two agents.

    Raises:
        ConfigError: a key outside an agent group, keys in different groups, bad ``partners``, an env
            without ``in_key``, or a group whose number of agents does not fit ``partners``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> message = PartnerMessage()
        >>> td = TensorDict({"agents": TensorDict({"q_history": torch.tensor([[[-1, 0, 1], [-1, -1, 0]]])},
        ...                                       batch_size=[1, 2])}, batch_size=[1])
        >>> message(td)["agents", "partner_q_history"].tolist()
        [[[-1, -1, 0], [-1, 0, 1]]]
    """

    #: Its reset state is in the tensordict, row by row: ``RowResetEnv`` may reset the ending rows alone.
    resets_rows = True

    def __init__(
        self,
        in_key: NestedKey = ("agents", "q_history"),
        out_key: NestedKey = ("agents", "partner_q_history"),
        *,
        partners: Sequence[int] | None = None,
    ) -> None:
        for name, key in (("in_key", in_key), ("out_key", out_key)):
            if not group_of(key):
                raise ConfigError(
                    f"PartnerMessage: {name}={key!r} must be a key inside an agent group, such as "
                    f"('agents', 'q_history'); the agent dim is that group's last batch dim."
                )
        if group_of(in_key) != group_of(out_key):
            raise ConfigError(
                f"PartnerMessage: in_key={in_key!r} and out_key={out_key!r} must be in the same agent group."
            )
        if partners is not None:
            if isinstance(partners, (str, int)) or not all(
                isinstance(p, int) and not isinstance(p, bool) for p in partners
            ):
                raise ConfigError(f"PartnerMessage: partners must be a sequence of agent indices, got {partners!r}.")
            partners = tuple(partners)
            self_messages = [i for i, p in enumerate(partners) if p == i]
            if self_messages or any(not 0 <= p < len(partners) for p in partners):
                raise ConfigError(
                    f"PartnerMessage: partners={list(partners)} must give each agent i another agent in "
                    f"0..{len(partners) - 1}, never i itself."
                )
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        self.partners = partners
        self._group = group_of(in_key)
        self.__dict__["_index"] = None  # long [agents], built for the group's size and device on first use

    @property
    def in_key(self) -> NestedKey:
        return self.in_keys[0]

    @property
    def out_key(self) -> NestedKey:
        return self.out_keys[0]

    def _partner_index(self, num_agents: int, device: torch.device) -> torch.Tensor:
        index = self.__dict__["_index"]
        if index is not None and len(index) == num_agents and index.device == device:
            return index
        if self.partners is None and num_agents != 2:
            raise ConfigError(
                f"PartnerMessage: the group {self._group!r} has {num_agents} agents; the default partners "
                f"(each agent the other) need 2. Pass partners=[...], one agent index per agent."
            )
        partners = (1, 0) if self.partners is None else self.partners
        if len(partners) != num_agents:
            raise ConfigError(
                f"PartnerMessage: partners={list(partners)} names {len(partners)} agents but the group "
                f"{self._group!r} has {num_agents}."
            )
        index = torch.tensor(partners, dtype=torch.long, device=device)
        self.__dict__["_index"] = index
        return index

    # ------------------------------------------------------------------ specs
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = spec_entry(observation_spec, self.in_key, "PartnerMessage", "the per-agent entry to pass on")
        dim = len(observation_spec[self._group].shape) - 1
        index = self._partner_index(observation_spec[self._group].shape[-1], torch.device("cpu"))
        if isinstance(spec, Bounded):  # each agent's message has its partner's bounds
            low, high = (bound.index_select(dim, index.to(bound.device)) for bound in (spec.space.low, spec.space.high))
            message = Bounded(low=low, high=high, shape=spec.shape, dtype=spec.dtype, device=spec.device)
        else:
            message = spec.clone()
        observation_spec[self.out_key] = message
        return observation_spec

    # ------------------------------------------------------------------ data
    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        value = require(tensordict, self.in_key, "PartnerMessage", "the per-agent entry to pass on")
        group = tensordict.get(self._group)
        index = self._partner_index(group.batch_size[-1], value.device)
        tensordict.set(self.out_key, value.index_select(group.batch_dims - 1, index))
        return tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        for td in (tensordict, tensordict.get("next", None)):
            if td is not None and self.in_key in td.keys(True, True):
                self._call(td)
        return tensordict

    def __repr__(self) -> str:
        return f"{type(self).__name__}(in_key={self.in_key!r}, out_key={self.out_key!r}, partners={self.partners})"
