"""What a partially observing agent reaches on a run's own episodes: the QMDP policy over the exact belief."""

from __future__ import annotations

from ..automata import LDGBA, product_tables
from ..defaults import DEFAULT_REWARD, DEFAULT_REWARD_MODE
from ..envs import PLPOMDP, make_product_env
from ..errors import ConfigError
from .belief import MAX_PRODUCT_STATES, BeliefFilter
from .belief_policy import BeliefPolicy
from .oracle import Oracle
from .pomdp_bounds import qmdp_bound
from .rollout import evaluate

__all__ = ["belief_yardstick", "yardstick_skip_reason"]


def yardstick_skip_reason(
    model: PLPOMDP, ldgba: LDGBA, *, epsilon: str = "action", reward_mode: str = DEFAULT_REWARD_MODE
) -> str | None:
    """Why :func:`belief_yardstick` cannot score this run (``None`` when it can).

    It needs the exact belief (a product of at most :data:`MAX_PRODUCT_STATES` states) and ε-jumps the
    agent chooses (``epsilon="action"``); with ``epsilon="random"`` the env jumps on its own, which the
    belief policy does not model.
    """
    if epsilon != "action":
        return f"epsilon={epsilon!r}: the env takes the ε-jumps at random, the belief policy chooses them"
    size = model.num_states * product_tables(ldgba, reward_mode=reward_mode).num_states
    if size > MAX_PRODUCT_STATES:
        return f"the product has {size:,} states, above MAX_PRODUCT_STATES={MAX_PRODUCT_STATES:,}"
    return None


def belief_yardstick(
    model: PLPOMDP,
    ldgba: LDGBA,
    *,
    gamma: float,
    steps: int,
    episodes: int,
    seed: int,
    num_envs: int | None = None,
    reward: float = DEFAULT_REWARD,
    reward_mode: str = DEFAULT_REWARD_MODE,
    oracle: Oracle | None = None,
) -> dict[str, float]:
    """:func:`evaluate` of the QMDP :class:`BeliefPolicy` on ``episodes`` episodes of the product env.

    The policy sees what a learner with a q history sees (observation indices, its own moves, the automaton
    state) and tracks the exact belief over world states; it acts on QMDP, the fully observable ``Q*``
    averaged over the belief. Its mean return is one a partially observing agent reaches (up to Monte
    Carlo error), so ``return / yardstick`` tells how far a learner is from the achievable where the
    ratio to the fully observable oracle cannot (no partially observing agent reaches that). On the
    office and grid maps the best of the bound policies of ``benchmarks/pomdp_yardstick.py`` (fast
    informed bound, point-based; minutes) scores within 1 % of it; this takes seconds. Same reward,
    discount and episodes as the run's evaluation when given its ``seed``.

    Args:
        model: the world.
        ldgba: the task automaton.
        gamma: the discount QMDP's ``Q*`` is computed for (the learner's).
        steps: world moves per episode.
        episodes: episodes scored.
        seed: seed of the episodes (``evaluate``'s).
        num_envs: envs stepped together (default: ``episodes``).
        reward, reward_mode: the product's reward.
        oracle: an :class:`Oracle` of the same world, task, reward and ``gamma`` to reuse.

    Returns:
        ``evaluate``'s metrics of the QMDP belief policy, with ``"policy": "qmdp_belief"``.

    Raises:
        ConfigError: a product too large for the exact belief (see :func:`yardstick_skip_reason`).

    Examples:
        >>> from torchrl_ltl.envs import office_model
        >>> model = office_model("one_direction")
        >>> task = LDGBA.from_ltl("GF(Print & F(a | c)) & G !S", aps=model.aps)
        >>> out = belief_yardstick(model, task, gamma=0.99, steps=50, episodes=8, seed=0)
        >>> out["policy"], out["episodes"], out["return_mean"] > 0
        ('qmdp_belief', 8, True)
    """
    reason = yardstick_skip_reason(model, ldgba, reward_mode=reward_mode)
    if reason is not None:
        raise ConfigError(f"belief_yardstick: {reason}.")
    belief = BeliefFilter(model, ldgba, reward=reward, reward_mode=reward_mode)
    policy = BeliefPolicy(belief, qmdp_bound(belief, gamma, oracle=oracle))
    env = make_product_env(model, ldgba, num_envs=num_envs or episodes, reward=reward, reward_mode=reward_mode,
                           seed=seed)  # fmt: skip
    try:
        out = evaluate(env, policy, episodes=episodes, steps=steps, seed=seed)
    finally:
        env.close(raise_if_closed=False)
    return {**out, "policy": "qmdp_belief"}
