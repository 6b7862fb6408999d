"""Scoring learned policies: the exact oracles of the fully observable products (one agent, the warehouse's two),
the bounds of what an agent seeing only observations and its automaton state can reach, and the warehouse team's
belief yardstick."""

from __future__ import annotations

from .agents_rollout import evaluate_agents
from .belief import MAX_PRODUCT_STATES, BeliefFilter
from .belief_policy import BeliefPolicy
from .belief_value import BeliefValue
from .joint_oracle import JointOracle, JointOraclePolicy
from .oracle import Oracle, OraclePolicy
from .point_based import point_based_lower_bound
from .pomdp_bounds import LookaheadValue, collect_beliefs, fast_informed_bound, qmdp_bound
from .rollout import evaluate
from .team_belief import TeamBelief, TeamBeliefPolicy
from .yardstick import belief_yardstick, yardstick_skip_reason

__all__ = [
    "MAX_PRODUCT_STATES",
    "BeliefFilter",
    "BeliefPolicy",
    "BeliefValue",
    "JointOracle",
    "LookaheadValue",
    "JointOraclePolicy",
    "Oracle",
    "OraclePolicy",
    "TeamBelief",
    "TeamBeliefPolicy",
    "collect_beliefs",
    "belief_yardstick",
    "evaluate",
    "evaluate_agents",
    "fast_informed_bound",
    "point_based_lower_bound",
    "qmdp_bound",
    "yardstick_skip_reason",
]
