"""Greedy evaluation of both warehouse agents: boxes delivered per agent, collisions, ratio to the joint oracle."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from tqdm import tqdm

from ..errors import ConfigError
from ..transforms import LDGBAProduct
from .joint_oracle import AGENT_METRICS, JointOracle
from .rollout import _check_policy, _find_product, _positive, _ratio_base

__all__ = ["evaluate_agents"]


def evaluate_agents(
    env: EnvBase,
    policy: TensorDictModuleBase,
    *,
    episodes: int,
    steps: int,
    seed: int = 0,
    oracle: JointOracle | Mapping[str, Any] | None = None,
    state_key: tuple[str, str] = ("agents", "state"),
    label_key: tuple[str, str] = ("agents", "label"),
    pickup: str = "a",
    delivery: str = "b",
    progress: bool = False,
) -> dict[str, Any]:
    """Greedy rollouts of a joint ``policy`` on the multi-agent warehouse stack, scored per agent.

    ``env`` is a ``TransformedEnv`` over a multi-agent world with one :class:`LDGBAProduct` on the agent
    group (:func:`~torchrl_ltl.envs.make_warehouse_env`'s); ``policy`` writes every agent's action
    (an :class:`~torchrl_ltl.modules.AgentwisePolicy`, or :meth:`JointOracle.policy`). It runs inside
    ``set_exploration_type(ExplorationType.DETERMINISTIC)`` and ``torch.no_grad()``; the env is seeded
    with ``seed`` and torch's global generator is forked and seeded too, so every policy meets the same
    episodes and the caller's random state is kept. An episode ends after ``steps`` moves (an env step on
    which at least one agent moved; a step on which every agent took an ε-jump holds the world) or when
    the env says done; later steps of its row are not counted. ``ceil(episodes / num_envs)`` batches run;
    the first ``episodes`` episodes are scored.

    Metrics, per agent as a tuple in agent order (the names of :meth:`JointOracle.expected`, so they
    compare directly): ``delivered`` (boxes dropped: the world label ``delivery`` perceived by a moving
    agent; the warehouse perceives it only while the agent carries a box) and ``delivered_std`` (over
    episodes), ``picked_up`` (``pickup`` perceived), ``accepting`` (accepting automaton transitions),
    ``reward`` (the agent's own ``reward_key`` sum); for the team ``return_mean`` / ``return_std`` (both
    agents' rewards summed), ``trap_rate`` (episodes in which an automaton entered its rejecting sink),
    ``collisions`` (the number of env steps, over all scored episodes, after which two agents stood on one
    cell, read from the privileged ``state_key``; the warehouse's conflict rule makes it 0) and
    ``episodes``, ``steps``. With ``oracle``: ``oracle_delivered`` and ``oracle_return`` (the oracle's
    exact expectations over ``steps`` steps), ``ratio_to_oracle`` (``return_mean / oracle_return``) and
    ``delivered_ratio`` (boxes delivered by the team over the oracle's).

    Args:
        env: the multi-agent product env (a fresh one, not the collector's: windows and histories are state).
        policy: a TensorDict module writing the agents' actions (the product's ``action_key``).
        episodes: number of episodes to score.
        steps: moves per episode (the paper's 300).
        seed: seed of the env and of the forked global generator.
        oracle: a :class:`JointOracle` of the same world and task (its :meth:`~JointOracle.expected` of
            ``steps`` is used) or that method's output.
        state_key: the agents' privileged cells ``[N, agents]``.
        label_key: the agents' world labels ``[N, agents]`` (bit ``i`` = ``env.aps[i]`` of the base env).
        pickup, delivery: the propositions of picking up and of delivering a box.
        progress: show a tqdm bar over the moves of each batch.

    Raises:
        ConfigError: a bad count, an env without one product or without ``pickup`` / ``delivery``
            propositions, an oracle of another kind, a policy choosing a masked action.

    Examples:
        >>> from torchrl_ltl.evaluation import JointOracle
        >>> from torchrl_ltl.envs import Warehouse
        >>> from torchrl_ltl.envs import make_warehouse_env
        >>> world = Warehouse("a . b\\n0 . 1")
        >>> oracle = JointOracle(world)
        >>> env = make_warehouse_env(200, world=world, seed=0)
        >>> out = evaluate_agents(env, oracle.policy(), episodes=200, steps=50, oracle=oracle)
        >>> out["collisions"], [round(d, 2) for d in out["oracle_delivered"]]
        (0, [7.41, 7.49])
        >>> all(abs(d - o) < 0.3 for d, o in zip(out["delivered"], out["oracle_delivered"]))
        True
    """
    episodes, steps = _positive("episodes", episodes), _positive("steps", steps)
    _check_policy(policy, "evaluate_agents")
    product = _find_product(env)
    aps = tuple(getattr(env.base_env, "aps", ()))
    missing = [p for p in (pickup, delivery) if p not in aps]
    if missing:
        raise ConfigError(
            f"evaluate_agents: the world's propositions {list(aps)} lack {missing}; pass pickup= and delivery= "
            "naming the propositions of picking up and of delivering a box."
        )
    bits = (aps.index(pickup), aps.index(delivery))
    expected = _oracle_metrics(oracle, steps)
    num_envs = env.batch_size.numel()
    batches: list[dict[str, torch.Tensor]] = []
    with torch.random.fork_rng(devices=[]), set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        torch.manual_seed(seed)
        env.set_seed(seed)
        for _ in range(math.ceil(episodes / num_envs)):
            batches.append(_run_batch(env, policy, product, steps, state_key, label_key, bits, progress))
    per_episode = {key: torch.cat([b[key] for b in batches])[:episodes].double() for key in batches[0]}
    team = per_episode["reward"].sum(-1)
    out: dict[str, Any] = {name: tuple(per_episode[name].mean(0).tolist()) for name in AGENT_METRICS}
    out["delivered_std"] = tuple(per_episode["delivered"].std(0).tolist()) if episodes > 1 else (0.0,) * len(team)
    out |= {
        "return_mean": float(team.mean()),
        "return_std": float(team.std()) if episodes > 1 else 0.0,
        "trap_rate": float(per_episode["trapped"].mean()),
        "collisions": int(per_episode["collisions"].sum()),
        "episodes": episodes,
        "steps": steps,
    }
    if expected is not None:
        oracle_return = _ratio_base(float(expected["return_mean"]), "evaluate_agents")
        oracle_delivered = tuple(expected["delivered"])
        out["oracle_delivered"], out["oracle_return"] = oracle_delivered, oracle_return
        out["ratio_to_oracle"] = out["return_mean"] / oracle_return
        total = sum(oracle_delivered)
        out["delivered_ratio"] = sum(out["delivered"]) / total if total else math.nan
    return out


def _oracle_metrics(oracle: JointOracle | Mapping[str, Any] | None, steps: int) -> Mapping[str, Any] | None:
    if oracle is None:
        return None
    if isinstance(oracle, JointOracle):
        return oracle.expected(steps)
    if isinstance(oracle, Mapping) and {"return_mean", "delivered"} <= set(oracle):
        return oracle
    raise ConfigError(
        f"evaluate_agents: oracle must be a JointOracle or the output of its expected(steps), got "
        f"{type(oracle).__name__}{'' if not isinstance(oracle, Mapping) else ' without return_mean / delivered'}."
    )


def _run_batch(
    env: EnvBase,
    policy: TensorDictModuleBase,
    product: LDGBAProduct,
    steps: int,
    state_key,
    label_key,
    bits: tuple[int, int],
    progress: bool,
) -> dict[str, torch.Tensor]:
    """One batch of episodes: per-row, per-agent sums ``[N, agents]`` and per-row flags / counts ``[N]``."""
    td = env.reset()
    q = td.get(product.q_key)
    (num, num_agents), device = q.shape, q.device
    sums = {name: torch.zeros(num, num_agents, dtype=torch.float64, device=device) for name in AGENT_METRICS}
    moves = torch.zeros(num, dtype=torch.long, device=device)
    collisions = torch.zeros(num, dtype=torch.long, device=device)
    trapped = torch.zeros(num, dtype=torch.bool, device=device)
    active = torch.ones(num, dtype=torch.bool, device=device)
    sink = product.ldgba.sink
    bar = tqdm(total=steps, desc="evaluate agents", disable=not progress, leave=False)
    # Each agent takes at most one ε-jump per episode (they lead into the deterministic part, which has
    # none), so steps + agents env steps bound a batch.
    for _ in range(steps + num_agents + 1):
        td = policy(td)
        _check_allowed(td.get(product.action_key), td.get(product.action_mask_key), active)
        td = env.step(td)
        nxt: TensorDictBase = td.get("next")
        moved = ~nxt.get(product.epsilon_step_key).reshape(num, num_agents)
        counted = moved & active[:, None]  # a held agent keeps its label: it perceived nothing new
        label = nxt.get(label_key).reshape(num, num_agents)
        sums["picked_up"] += counted * (label >> bits[0] & 1)
        sums["delivered"] += counted * (label >> bits[1] & 1)
        sums["accepting"] += nxt.get(product.accepting_key).reshape(num, num_agents) & active[:, None]
        sums["reward"] += nxt.get(product.reward_key).reshape(num, num_agents).double() * active[:, None]
        cells = nxt.get(state_key).reshape(num, num_agents).sort(-1).values
        collisions += active & (cells.diff(dim=-1) == 0).any(-1)
        if sink is not None:
            entered = (nxt.get(product.q_key) == sink) & (td.get(product.q_key) != sink)
            trapped |= active & entered.reshape(num, num_agents).any(-1)
        moves += active & moved.any(-1)
        active &= (moves < steps) & ~nxt.get("done").reshape(num)
        bar.update(int(moves.max()) - bar.n)
        if not active.any():
            break
        td = step_mdp(td)
    else:
        raise RuntimeError(f"evaluate_agents: episodes did not finish {steps} moves within the step bound.")
    bar.close()
    return {**sums, "collisions": collisions, "trapped": trapped}


def _check_allowed(action: torch.Tensor, mask: torch.Tensor, active: torch.Tensor) -> None:
    allowed = mask.gather(-1, action.unsqueeze(-1)).squeeze(-1)
    bad = active.reshape(-1, *([1] * (allowed.ndim - 1))) & ~allowed
    if bad.any():
        agents = bad.nonzero()[:, -1].unique().tolist()
        raise ConfigError(
            f"evaluate_agents: the policy chose masked actions {action[bad][:5].tolist()} for agents {agents} "
            "(allowed: action_mask); build each agent's actor with action_mask_key (make_agent_q_actors does)."
        )
