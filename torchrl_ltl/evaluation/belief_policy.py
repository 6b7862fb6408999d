"""A TensorDict policy that tracks the exact belief and acts greedily on a belief value (QMDP, FIB, PBVI)."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey

from ..automata import extended_state
from .belief import BeliefFilter
from .belief_value import BeliefValue

__all__ = ["BeliefPolicy"]


class BeliefPolicy(TensorDictModuleBase):
    """Acts on the product env from what the agent sees: the observation index and the automaton state.

    The belief is the policy's state and lives in the tensordict under ``belief_key`` (``"probs"``
    ``[N, S]``, and the ``"z"`` and ``"action"`` it was updated for), so ``step_mdp`` carries it to the next
    step as TorchRL's recurrent modules carry theirs. A tensordict without it (a fresh ``env.reset()``)
    starts every row from its first percept; rows flagged by ``init_key`` (TorchRL's ``InitTracker``, when
    present) restart too. After an ε-jump the world is held and the belief kept. The action is the
    maximiser of ``value`` at ``(belief, z)``; it reads no privileged key (no ``"state"``, no ``"label"``).

    Args:
        belief: the filter of the env's world and task.
        value: the value to act on (:func:`qmdp_bound`, :func:`fast_informed_bound`,
            :func:`point_based_lower_bound`).
        observation_key, q_key, visited_key, action_key, belief_key, init_key: tensordict keys.

    Examples:
        >>> from torchrl_ltl.envs import make_product_env, office_model
        >>> from torchrl_ltl.evaluation import BeliefFilter, evaluate, qmdp_bound
        >>> model, task = office_model("one_direction"), "GF(Print & F(a | c)) & G !S"
        >>> belief = BeliefFilter(model, task)
        >>> policy = BeliefPolicy(belief, qmdp_bound(belief, 0.99))
        >>> env = make_product_env(model, belief.ldgba, num_envs=4, seed=0)
        >>> out = evaluate(env, policy, episodes=4, steps=20)
        >>> out["return_mean"] >= 0
        True
    """

    def __init__(
        self,
        belief: BeliefFilter,
        value: BeliefValue,
        *,
        observation_key: NestedKey = "observation_index",
        q_key: NestedKey = "q",
        visited_key: NestedKey = "visited",
        action_key: NestedKey = "action",
        belief_key: NestedKey = "belief",
        init_key: NestedKey = "is_init",
    ) -> None:
        super().__init__()
        self.belief, self.value = belief, value
        self.num_visited = belief.tables.num_visited
        self.in_keys = [observation_key, q_key] + ([visited_key] if self.num_visited > 1 else [])
        self.out_keys = [action_key, belief_key]
        self.init_key = init_key

    def _z(self, tensordict: TensorDictBase) -> torch.Tensor:
        visited = tensordict.get(self.in_keys[2]).reshape(-1) if self.num_visited > 1 else None
        return extended_state(tensordict.get(self.in_keys[1]).reshape(-1), visited, self.num_visited)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        observation = tensordict.get(self.in_keys[0]).reshape(-1)
        z = self._z(tensordict)
        state = tensordict.get(self.out_keys[1], None)
        init = tensordict.get(self.init_key, None)
        restart = torch.ones_like(z, dtype=torch.bool) if state is None else torch.zeros_like(z, dtype=torch.bool)
        if init is not None:
            restart |= init.reshape(-1).bool()
        b = torch.empty(len(z), self.belief.num_states, dtype=torch.float64)
        if restart.any():
            b[restart] = self.belief.reset(observation[restart], z[restart])
        go_on = ~restart
        if go_on.any():
            b[go_on], _ = self.belief.update(
                state.get("probs").reshape(len(z), -1)[go_on],
                state.get("z").reshape(-1)[go_on],
                state.get("action").reshape(-1)[go_on],
                observation[go_on],
                z[go_on],
            )
        _, action = self.value.evaluate(b, z)
        shape = tensordict.batch_size
        tensordict.set(self.out_keys[0], action.reshape(shape))
        tensordict.set(
            self.out_keys[1],
            TensorDict(
                {"probs": b.reshape(*shape, -1), "z": z.reshape(shape), "action": action.reshape(shape)},
                batch_size=shape,
            ),
        )
        return tensordict
