"""Decentralised agents on TorchRL's multi-agent layout: one Q-value actor per agent, each on its own slice.

The env keeps per-agent entries under an agent group (``("agents", "observation_window")`` ``[N, 2, W, F]``,
agent dim after the batch dims). Each agent's actor is a plain :class:`~torchrl.modules.QValueActor` with
its own parameters, over the per-agent key names (``"observation_window"``, ``"q_history"``,
``"partner_q_history"``, ``"action_mask"``); it runs on the agent's slice of the group,
``td["agents"][..., i]``, a tensordict of batch ``[N]``. :class:`AgentwisePolicy` does that for acting
(collectors, evaluation); :func:`agent_transitions` gives the slice of a replay-buffer batch, with the shared
done, that agent ``i``'s own :class:`~torchrl.objectives.DQNLoss` reads with its default keys.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Bounded, Categorical
from torchrl.envs import EnvBase
from torchrl.modules import QValueActor

from ..errors import ConfigError
from .builders import _merge, _spec_entry, _vocab_from_spec
from .dual_lstm import DualLSTMQNet
from .message_q_net import MessageDualLSTMQNet

__all__ = ["AgentwisePolicy", "agent_transitions", "make_agent_q_actors"]

#: The shared entries of a multi-agent transition, kept at the root by the env, and the number of steps an n-step
#: sample spans (TorchRL's MultiStepTransform, read by the loss's discount).
SHARED_KEYS = ("done", "terminated", "truncated", "steps_to_next_obs")


def make_agent_q_actors(
    env: EnvBase,
    *,
    group: str = "agents",
    message: bool = True,
    observation_key: str = "observation_window",
    history_key: str = "q_history",
    message_key: str = "partner_q_history",
    action_mask_key: str | None = "action_mask",
    action_value_key: str = "action_value",
    **net_kwargs,
) -> list[QValueActor]:
    """One :class:`~torchrl.modules.QValueActor` per agent of ``env``'s ``group``, parameters not shared.

    Sizes come from the specs of the group's entries (``(group, observation_key)`` ``[agents, W, F]``,
    ``(group, history_key)`` ``[agents, k]`` with its vocabulary and padding id, ``(group, "action")``
    ``Categorical(A + E)``), as :func:`make_q_actor` reads them for one agent. With ``message`` (default)
    each network is a :class:`MessageDualLSTMQNet` reading ``(observation_key, history_key, message_key)``
    (the paper's warehouse network); without, a :class:`DualLSTMQNet` on the first two (no communication,
    an ablation). Each actor reads and writes the per-agent names (``"action"``, ``action_value_key``,
    ``"chosen_action_value"``): run it on the agent's slice, through :class:`AgentwisePolicy` or
    :func:`agent_transitions`.

    Args:
        env: a multi-agent env such as :func:`~torchrl_ltl.envs.make_warehouse_env`'s.
        group: the agent group key.
        message: give each network the partner's q history (the paper) or not.
        observation_key, history_key, message_key, action_mask_key, action_value_key: per-agent key names
            inside the group (``action_mask_key=None``: no mask).
        **net_kwargs: passed to every network (e.g. ``history_encoding="embedding"``).

    Returns:
        A list with one actor per agent, in agent order; no parameter is shared between them.

    Raises:
        ConfigError: the env has no such group or entries, or sizes that do not fit each other.

    Examples:
        >>> from torchrl_ltl.envs import make_warehouse_env
        >>> env = make_warehouse_env(3, seed=0)
        >>> actors = make_agent_q_actors(env)
        >>> len(actors), type(actors[0].module[0].module).__name__
        (2, 'MessageDualLSTMQNet')
        >>> td = env.reset()
        >>> actors[1](td["agents"][:, 1])["action"].shape
        torch.Size([3])
    """
    if not isinstance(env, EnvBase):
        raise ConfigError(f"make_agent_q_actors: env must be a TorchRL env, got {type(env).__name__}.")
    spec = env.full_observation_spec_unbatched
    if group not in spec.keys():
        raise ConfigError(
            f"make_agent_q_actors: the env has no agent group {group!r} in its observation spec; "
            f"top-level keys: {sorted(str(k) for k in spec.keys())}."
        )
    if spec[group].ndim != 1:
        raise ConfigError(
            f"make_agent_q_actors: the group {group!r} has per-env shape {list(spec[group].shape)}; expected "
            "[agents] (one agent dim after the batch dims)."
        )
    num_agents = spec[group].shape[0]
    window = _spec_entry(spec, (group, observation_key), "observation window")
    if window.ndim != 3:
        raise ConfigError(
            f"make_agent_q_actors: ({group!r}, {observation_key!r}) has per-env shape {list(window.shape)}; "
            "expected [agents, W, F]."
        )
    inputs = [history_key, message_key] if message else [history_key]
    vocab = []
    for key in inputs:
        history = _spec_entry(spec, (group, key), "q history of each agent" if key == history_key else "message")
        size = _vocab_from_spec(history)
        if size is None:
            raise ConfigError(f"make_agent_q_actors: cannot read the vocabulary from ({group!r}, {key!r}): {history}.")
        if isinstance(history, Bounded) and int(history.space.low.min()) < 0:
            _merge("pad_value", net_kwargs.get("pad_value", -1), int(history.space.low.min()))
        vocab.append((size, history.shape[-1]))
    if message and vocab[0][1] != vocab[1][1]:
        raise ConfigError(
            f"make_agent_q_actors: the q history has length {vocab[0][1]} but the message {vocab[1][1]}; "
            "both come from AutomatonHistory(k)."
        )
    action = _spec_entry(env.full_action_spec_unbatched, (group, "action"), "each agent's action")
    if not isinstance(action, Categorical):
        raise ConfigError(f"make_agent_q_actors: ({group!r}, 'action') must be Categorical, got {action}.")
    num_actions = int(action.space.n)
    if action_mask_key is not None:
        mask = _spec_entry(spec, (group, action_mask_key), "action mask; pass action_mask_key=None")
        if mask.shape[-1] != num_actions:
            raise ConfigError(
                f"make_agent_q_actors: ({group!r}, {action_mask_key!r}) has {mask.shape[-1]} entries per agent "
                f"but there are {num_actions} actions."
            )
    sizes = {"window_length": window.shape[-2], "history_length": vocab[0][1], **net_kwargs}
    if message:
        sizes["partner_vocab"] = vocab[1][0]
    net_class = MessageDualLSTMQNet if message else DualLSTMQNet
    agent_action = Categorical(num_actions, device=action.device, dtype=action.dtype)
    return [
        QValueActor(
            net_class(window.shape[-1], num_actions, vocab[0][0], **sizes),
            in_keys=[observation_key, *inputs],
            spec=agent_action.clone(),
            action_mask_key=action_mask_key,
            action_value_key=action_value_key,
        )
        for _ in range(num_agents)
    ]


class AgentwisePolicy(TensorDictModuleBase):
    """Acts for every agent of a group, each agent's module on its own slice; the outputs stacked back.

    Module ``i`` receives ``td[group][..., i]`` (the agent's entries, batch ``[*B]``) and writes per-agent
    keys (``"action"``, ``"action_value"`` ...); the policy stacks them along the agent dim into
    ``(group, key)``. Typical modules: the actors of :func:`make_agent_q_actors`, or
    ``TensorDictSequential(actor, make_egreedy_module(actor))`` for each agent's own exploration.

    Args:
        modules: one tensordict module per agent, in agent order, all writing the same keys.
        group: the agent group key.

    Raises:
        ConfigError: no modules, modules writing different keys, or (in ``forward``) a group with another
            number of agents.

    Examples:
        >>> from torchrl_ltl.envs import make_warehouse_env
        >>> env = make_warehouse_env(3, seed=0)
        >>> policy = AgentwisePolicy(make_agent_q_actors(env))
        >>> policy.out_keys
        [('agents', 'action'), ('agents', 'action_value'), ('agents', 'chosen_action_value')]
        >>> env.rollout(4, policy)["agents", "action"].shape
        torch.Size([3, 4, 2])
    """

    def __init__(self, modules: Sequence[TensorDictModuleBase], group: str = "agents") -> None:
        super().__init__()
        modules = list(modules)
        if not modules or not all(isinstance(m, TensorDictModuleBase) for m in modules):
            raise ConfigError(
                f"AgentwisePolicy: modules must be a non-empty sequence of tensordict modules, one per agent, "
                f"got {[type(m).__name__ for m in modules]}."
            )
        out_keys = list(modules[0].out_keys)
        for i, module in enumerate(modules[1:], 1):
            if set(module.out_keys) != set(out_keys):
                raise ConfigError(
                    f"AgentwisePolicy: agent {i}'s module writes {module.out_keys}, agent 0's {out_keys}; "
                    "every agent's module must write the same keys."
                )
        agent_in_keys = list(dict.fromkeys(key for m in modules for key in m.in_keys))
        self.agents = nn.ModuleList(modules)
        self.group = group
        self._agent_in_keys, self._agent_out_keys = agent_in_keys, out_keys
        self.in_keys = [_in_group(group, key) for key in agent_in_keys]
        self.out_keys = [_in_group(group, key) for key in out_keys]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        agents = tensordict.get(self.group)
        if agents.batch_size[-1:] != torch.Size([len(self.agents)]):
            raise ConfigError(
                f"AgentwisePolicy: {len(self.agents)} modules but the group {self.group!r} has batch "
                f"{list(agents.batch_size)} (agents last)."
            )
        inputs = agents.select(*self._agent_in_keys)
        outputs = [module(inputs[..., i]) for i, module in enumerate(self.agents)]
        dim = agents.batch_dims - 1
        for key in self._agent_out_keys:
            agents.set(key, torch.stack([out.get(key) for out in outputs], dim))
        return tensordict


def agent_transitions(
    tensordict: TensorDictBase, agent: int, *, group: str = "agents", shared_keys: Sequence[str] = SHARED_KEYS
) -> TensorDictBase:
    """Agent ``agent``'s view of a batch of transitions, for its own :class:`~torchrl.objectives.DQNLoss`.

    The root holds the agent's entries of ``tensordict[group]`` and ``"next"`` those of
    ``tensordict["next", group]`` (batch ``[*B]``, the agent dim indexed away), plus the shared
    ``shared_keys`` of the root and of ``"next"`` where present (the env's one done, each ``[*B, 1]``; an
    n-step sample's ``"steps_to_next_obs"``), so the loss reads ``"action"``, ``("next", "reward")``,
    ``("next", "done")``, ``("next", "terminated")``, the n-step discount and the actor's inputs with its
    default keys. The tensors are views of ``tensordict``'s.

    Args:
        tensordict: transitions with batch ``[*B]``, e.g. a replay-buffer sample.
        agent: the agent's index in the group.
        group: the agent group key.
        shared_keys: root-level entries every agent shares.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> step = lambda: TensorDict({"agents": TensorDict({"q": torch.tensor([[0, 1]])}, [1, 2]),
        ...                            "done": torch.tensor([[False]])}, [1])
        >>> batch = step().set("next", step())
        >>> view = agent_transitions(batch, 1)
        >>> view["q"].tolist(), view["next", "done"].shape
        ([1], torch.Size([1, 1]))
    """
    agents = tensordict.get(group, None)
    next_agents = tensordict.get(("next", group), None)
    if agents is None or next_agents is None:
        raise ConfigError(
            f"agent_transitions: the batch needs the agent group {group!r} at the root and in 'next'; keys "
            f"present: {sorted(str(k) for k in tensordict.keys())}."
        )
    num_agents = agents.batch_size[-1]
    if isinstance(agent, bool) or not isinstance(agent, int) or not 0 <= agent < num_agents:
        raise ConfigError(f"agent_transitions: agent={agent!r} must be an agent index in 0..{num_agents - 1}.")
    root, nxt = agents[..., agent], next_agents[..., agent]
    for view, source in ((root, tensordict), (nxt, tensordict.get("next"))):
        for key in shared_keys:
            if key in source.keys():
                view.set(key, source.get(key))
    return root.set("next", nxt)


def _in_group(group: str, key: NestedKey) -> tuple[str, ...]:
    return (group, key) if isinstance(key, str) else (group, *key)
