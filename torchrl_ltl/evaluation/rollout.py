"""Greedy evaluation of a TensorDict policy on a product env: return, acceptance and trap metrics."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from tqdm import tqdm

from ..errors import ConfigError
from ..transforms import LDGBAProduct
from .oracle import Oracle

__all__ = ["evaluate"]


def _find_product(env: EnvBase) -> LDGBAProduct:
    transforms = []
    while isinstance(env, TransformedEnv):
        transform = env.transform
        transforms += list(transform) if hasattr(transform, "transforms") else [transform]
        env = env.base_env
    products = [t for t in transforms if isinstance(t, LDGBAProduct)]
    if len(products) != 1:
        raise ConfigError(
            f"evaluate needs a TransformedEnv with exactly one LDGBAProduct (see make_product_env), found "
            f"{len(products)} among {[type(t).__name__ for t in transforms]}."
        )
    return products[0]


def _positive(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"evaluate: {name} must be an integer >= 1, got {value!r}.")
    return value


def _check_policy(policy: object, owner: str) -> None:
    if not callable(policy):
        raise ConfigError(
            f"{owner}: policy must be a TensorDict module writing the action (e.g. make_q_actor(...) or "
            f"Oracle(...).policy()), got {type(policy).__name__}."
        )


def _ratio_base(value: float, owner: str, name: str = "oracle") -> float:
    """The return a ratio divides by (the oracle's expected return, a yardstick): a positive finite number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ConfigError(
            f"{owner}: the {name}'s return is {value!r}; a ratio to it needs a positive finite return "
            f"(a task that never pays on this world has none). Pass {name}=None for no ratio."
        )
    return float(value)


def evaluate(
    env: EnvBase,
    policy: TensorDictModuleBase,
    *,
    episodes: int,
    steps: int,
    seed: int = 0,
    oracle: Oracle | float | None = None,
    yardstick: float | None = None,
    progress: bool = False,
) -> dict[str, float]:
    """Greedy rollouts of ``policy`` on a product env: ``episodes`` episodes of ``steps`` world moves.

    Runs inside ``set_exploration_type(ExplorationType.DETERMINISTIC)`` and ``torch.no_grad()``. ε-steps
    (``("next", "epsilon_step")``, the world held) do not count as moves. An episode ends after
    ``steps`` moves or when the env says done (the rejecting sink with ``terminate_on_sink``, or the
    env's own time limit); later steps of its row are not counted. The env batch runs in parallel;
    ``ceil(episodes / num_envs)`` batches are run, and only the first ``episodes`` episodes are scored.
    The env is seeded with ``seed`` and torch's global generator (the product's random ε-jumps) is forked
    and seeded too, so every policy starts from the same episodes and the caller's random state is kept.

    Metrics per episode (the same as :meth:`Oracle.expected`, so they compare directly): ``return_mean``
    / ``return_std`` (undiscounted sum of ``("next", "reward")``, task and world reward),
    ``accepting_mean`` (accepting transitions), ``trap_rate`` (share of episodes whose automaton entered
    the rejecting sink), plus ``episodes`` and ``steps``; and ``ratio_to_oracle`` = ``return_mean`` over
    the oracle's expected return when ``oracle`` is given (an :class:`Oracle`, whose
    :meth:`~Oracle.expected` of ``steps`` is used, or that value as a float); and ``ratio_to_yardstick`` =
    ``return_mean`` over ``yardstick`` when given (the return of a partially observing agent, e.g.
    :func:`belief_yardstick`'s).

    Args:
        env: a product env (a ``TransformedEnv`` holding one :class:`~torchrl_ltl.transforms.LDGBAProduct`,
            e.g. from :func:`~torchrl_ltl.envs.make_product_env`); a fresh one, not the collector's.
        policy: any TensorDict module writing ``"action"``.
        episodes: number of episodes to score.
        steps: world moves per episode.
        seed: seed of the env and of the forked global generator.
        oracle: an :class:`Oracle` or its expected return, for ``ratio_to_oracle``.
        yardstick: a return to divide by for ``ratio_to_yardstick``.
        progress: show a tqdm bar over the steps of each batch.

    Raises:
        ConfigError: a bad count, an env without a product, a policy that takes a masked action (a
            masked ε action is a self-loop, so a greedy policy taking one would never finish).

    Examples:
        >>> from torchrl_ltl.automata import LDGBA
        >>> from torchrl_ltl.envs import paper_gridworld
        >>> from torchrl_ltl.evaluation import Oracle
        >>> from torchrl_ltl.envs import make_product_env
        >>> model, gf_b = paper_gridworld("goal"), LDGBA(["a", "b"], [[0] * 4], [[0, 0, 1, 1]])
        >>> oracle = Oracle(model, gf_b, gamma=0.98)
        >>> env = make_product_env(model, gf_b, num_envs=64, seed=0)
        >>> out = evaluate(env, oracle.policy(), episodes=64, steps=50, oracle=oracle)
        >>> sorted(out)
        ['accepting_mean', 'episodes', 'ratio_to_oracle', 'return_mean', 'return_std', 'steps', 'trap_rate']
        >>> 0.8 < out["ratio_to_oracle"] < 1.2
        True
    """
    episodes, steps = _positive("episodes", episodes), _positive("steps", steps)
    _check_policy(policy, "evaluate")
    product = _find_product(env)
    if isinstance(oracle, Oracle):
        oracle = oracle.expected(steps)["return_mean"]
    elif oracle is not None and (isinstance(oracle, bool) or not isinstance(oracle, (int, float))):
        raise ConfigError(f"evaluate: oracle must be an Oracle or its expected return, got {type(oracle).__name__}.")
    if oracle is not None:
        oracle = _ratio_base(oracle, "evaluate")
    if yardstick is not None:
        yardstick = _ratio_base(yardstick, "evaluate", "yardstick")
    num_envs = env.batch_size.numel()
    returns, accepting, trapped = [], [], []
    with torch.random.fork_rng(devices=[]), set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        torch.manual_seed(seed)
        env.set_seed(seed)
        for _ in range(math.ceil(episodes / num_envs)):
            ret, acc, trap = _run_batch(env, policy, product, steps, progress)
            returns.append(ret)
            accepting.append(acc)
            trapped.append(trap)
    ret = torch.cat(returns)[:episodes].double()
    out = {
        "return_mean": float(ret.mean()),
        "return_std": float(ret.std()) if episodes > 1 else 0.0,
        "accepting_mean": float(torch.cat(accepting)[:episodes].double().mean()),
        "trap_rate": float(torch.cat(trapped)[:episodes].double().mean()),
        "episodes": episodes,
        "steps": steps,
    }
    if oracle is not None:
        out["ratio_to_oracle"] = out["return_mean"] / oracle
    if yardstick is not None:
        out["ratio_to_yardstick"] = out["return_mean"] / yardstick
    return out


def _run_batch(
    env: EnvBase, policy: TensorDictModuleBase, product: LDGBAProduct, steps: int, progress: bool
) -> tuple[torch.Tensor, ...]:
    """One batch of episodes; returns per-row return, accepting count and trapped flag."""
    td = env.reset()
    shape, device = td.batch_size, td.device
    moves = torch.zeros(shape, dtype=torch.long, device=device)
    active = torch.ones(shape, dtype=torch.bool, device=device)
    ret = torch.zeros(shape, dtype=torch.float64, device=device)
    acc = torch.zeros(shape, dtype=torch.long, device=device)
    trapped = torch.zeros(shape, dtype=torch.bool, device=device)
    sink = product.ldgba.sink
    action_key, mask_key = product.action_key, product.action_mask_key
    # Each episode makes `steps` moves and at most one ε-jump (ε-jumps lead into the deterministic part,
    # which has none), so 2 * steps + 1 env steps bound every batch.
    bar = tqdm(total=steps, desc="evaluate", disable=not progress, leave=False)
    for _ in range(2 * steps + 1):
        td = policy(td)
        _check_allowed(td.get(action_key), td.get(mask_key), active)
        td = env.step(td)
        nxt: TensorDictBase = td.get("next")
        ret += nxt.get(product.reward_key).reshape(shape).double() * active
        acc += nxt.get(product.accepting_key).reshape(shape) & active
        if sink is not None:
            trapped |= active & (nxt.get(product.q_key) == sink) & (td.get(product.q_key) != sink)
        moved = ~nxt.get(product.epsilon_step_key).reshape(shape)
        moves += moved & active
        active &= (moves < steps) & ~nxt.get("done").reshape(shape)
        if progress:
            bar.update(int(moves.max()) - bar.n)
        if not active.any():
            break
        td = step_mdp(td)
    else:
        raise RuntimeError(f"evaluate: episodes did not finish {steps} moves within {2 * steps + 1} env steps.")
    bar.close()
    return ret.reshape(-1), acc.reshape(-1), trapped.reshape(-1)


def _check_allowed(action: torch.Tensor, mask: torch.Tensor, active: torch.Tensor) -> None:
    allowed = mask.gather(-1, action.unsqueeze(-1)).squeeze(-1)
    bad = active & ~allowed
    if bad.any():
        raise ConfigError(
            f"evaluate: the policy chose masked actions {action[bad][:5].tolist()} (allowed: action_mask); "
            "build it with action_mask_key (make_q_actor does) so greedy actions respect the mask."
        )
