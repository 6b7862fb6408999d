"""The library's defaults, each defined once: every function, env, oracle and recipe config reads them here.

The reward and discount are the paper's (Li, Cai, Kan, Xiao): 10 per rewarded automaton transition, γ = 0.99
on the task maps. The reward mode is ``"frontier"`` because Spot keeps generalized acceptance: on
``GF(a & F b)`` (one state, one set for ``a`` and one for ``b``) it pays each set once per round, where
``"accepting"`` would pay for standing on ``a``; on an automaton with a single acceptance set it is the
paper's product reward. The window and history lengths are the paper's Task 2 values.

Examples:
    >>> from torchrl_ltl import defaults
    >>> defaults.DEFAULT_REWARD, defaults.DEFAULT_REWARD_MODE, defaults.DEFAULT_GAMMA
    (10.0, 'frontier', 0.99)
"""

from __future__ import annotations

__all__ = [
    "DEFAULT_GAMMA",
    "DEFAULT_HISTORY_SIZE",
    "DEFAULT_OBS_WINDOW",
    "DEFAULT_REWARD",
    "DEFAULT_REWARD_MODE",
    "DEFAULT_WINDOW_OF",
]

#: Reward of a rewarded automaton transition.
DEFAULT_REWARD = 10.0
#: How the product pays (see :data:`torchrl_ltl.automata.REWARD_MODES`).
DEFAULT_REWARD_MODE = "frontier"
#: Discount of the learner and of the oracle.
DEFAULT_GAMMA = 0.99
#: ``j + 1``: observations in the agent's window.
DEFAULT_OBS_WINDOW = 5
#: ``k``: entries of the automaton-state or label history.
DEFAULT_HISTORY_SIZE = 3
#: What the observation window holds: ``"observation"`` (the features, float ``[N, j + 1, F]``) or
#: ``"observation_index"`` (the observation ids, long ``[N, j + 1]``; see ``make_product_env``).
DEFAULT_WINDOW_OF = "observation"
