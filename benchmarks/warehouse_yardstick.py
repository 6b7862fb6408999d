"""The warehouse's team yardstick: QMDP over the exact belief of both agents' pooled percepts, beside the oracle.

Usage:
    python benchmarks/warehouse_yardstick.py [--episodes 512] [--steps 300] [--seed 12345] [--num-envs 64]
        [--learned results/warehouse/marl_warehouse/seed0/metrics.json] [--reevaluate]
        [--out results/warehouse/team_yardstick.json]

The ratio of the warehouse table divides by the joint oracle, which sees both agents' cells. Each agent's own
POMDP depends on its partner's policy, so no single-agent yardstick exists; what is tractable is the
centralised one: :class:`~torchrl_ltl.evaluation.TeamBeliefPolicy`, the exact Bayes filter over the joint
product state (cells, boxes, automaton states; 13,776 states) given both agents' observation indices, both
actions and both automaton states (the union of what the decentralised agents perceive), acting on the joint
oracle's ``Q*`` averaged over that belief. A team that pools all its information reaches its return, and
decentralised agents are at most as well informed, so it is a reachable team figure.

It runs through the recipe's stack (``make_warehouse_env``: the paper's map, ``GF(a & F b)``, reward
redesign, reward 10, γ 0.99) and is scored by ``evaluate_agents`` on the learned run's final-evaluation
episodes (512 episodes of 300 steps, env seed 12345 over 64 envs: the recorded run's ``eval`` settings),
so that the learned policy, the yardstick and the joint oracle's policy (also run here, on the same
episodes) meet the same draws. Printed and written to ``--out``: boxes delivered per agent (mean ± standard
error), team return, collisions, trap rate, seconds; the ratios to the joint oracle's exact expectation; how
concentrated the belief is over every step of every episode (mean probability of the most likely joint
state, of the most likely cell pair and of the most likely box and automaton column, fraction of steps with
one joint state in the support or with probability ≥ 0.99 on one, mean support size, how often the most
likely state is the true one); and, from
``--learned`` (a ``recipes/marl_warehouse.py`` ``metrics.json``, its ``final`` evaluation), the learned
agents' figures and their ratio to the yardstick; with ``--reevaluate``, the same agents (the run's
``model.pt``, greedy) scored again on this script's episodes, a paired comparison on the same draws.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import torch

from torchrl_ltl.envs import Warehouse, make_warehouse_env, warehouse_automaton
from torchrl_ltl.evaluation import JointOracle, TeamBeliefPolicy, evaluate_agents
from torchrl_ltl.modules import AgentwisePolicy, make_agent_q_actors
from torchrl_ltl.training import WarehouseConfig, load_config, make_warehouse_stack

REWARD_MODE, REWARD = "redesign", 10.0
#: Support of a belief: joint states with more probability than this.
SUPPORT = 1e-12


class Concentration:
    """Wraps the team policy and sums, over each call, how concentrated its belief is."""

    def __init__(self, policy: TeamBeliefPolicy, oracle: JointOracle) -> None:
        self.policy, self.oracle = policy, oracle
        self.sums: dict[str, float] = {}
        self.count = 0

    def __call__(self, td):
        td = self.policy(td)
        probs = td.get((self.policy.out_keys[1], "probs"))
        flat = probs.flatten(1)
        top, mode = flat.max(-1)
        cells, box, q = td["agents", "state"], td["agents", "box"], td["agents", "q"]
        true = (
            self.oracle.pair_id[cells[:, 0], cells[:, 1]] * self.oracle.num_columns
            + self.oracle.column_id[box[:, 0], box[:, 1], q[:, 0], q[:, 1]]
        )
        support = (flat > SUPPORT).sum(-1)
        stats = {
            "mean_max_prob": top,
            "mean_max_pair_prob": probs.sum(-1).amax(-1),
            "mean_max_column_prob": probs.sum(1).amax(-1),
            "single_state": (support == 1).double(),
            "max_prob_at_least_0.99": (top >= 0.99).double(),
            "mean_support": support.double(),
            "mode_is_true_state": (mode == true).double(),
            "true_state_prob": flat.gather(1, true[:, None]).squeeze(1),
        }
        for name, value in stats.items():
            self.sums[name] = self.sums.get(name, 0.0) + float(value.sum())
        self.count += len(top)
        return td

    def summary(self) -> dict[str, float]:
        return {name: total / self.count for name, total in self.sums.items()} | {"steps_seen": self.count}


def _per_agent(out: dict, episodes: int) -> str:
    return " / ".join(
        f"{d:.2f} ± {s / math.sqrt(episodes):.2f}" for d, s in zip(out["delivered"], out["delivered_std"], strict=True)
    )


def _scored(out: dict, seconds: float) -> dict:
    keys = ("delivered", "delivered_std", "picked_up", "return_mean", "return_std", "trap_rate", "collisions")
    keys += ("ratio_to_oracle", "delivered_ratio", "episodes", "steps")
    return {k: out[k] for k in keys} | {"seconds": round(seconds, 2)}


def _reevaluate(record: dict, weights: Path, world: Warehouse, ldgba, exact: dict, args) -> tuple[dict, float]:
    """The recorded run's greedy agents (its ``model.pt``) scored by ``evaluate_agents`` on these episodes."""
    saved = record["config"]
    config = load_config({"env": saved["env"], "network": saved["network"]}, WarehouseConfig)
    env_cfg = config.env
    ours = (None, REWARD, REWARD_MODE, world.grid.move_success, world.grid.observe_correct)
    theirs = (env_cfg.task, env_cfg.reward, str(env_cfg.reward_mode), env_cfg.move_success, env_cfg.observe_correct)
    if ours != theirs:
        raise SystemExit(f"the recorded run's (task, reward, reward mode, noise) {theirs} are not this script's {ours}")
    env = make_warehouse_stack(config.env, world, ldgba, num_envs=args.num_envs, seed=args.seed)
    actors = make_agent_q_actors(env, group="agents", message=config.network.message, **config.network.sizes())
    for actor, state in zip(actors, torch.load(weights, weights_only=False)["actors"], strict=True):
        actor.load_state_dict(state)
    start = time.perf_counter()
    out = evaluate_agents(
        env, AgentwisePolicy(actors, group="agents"), episodes=args.episodes, steps=args.steps, seed=args.seed,
        oracle=exact,
    )  # fmt: skip
    return out, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=512)
    parser.add_argument("--steps", type=int, default=300, help="steps per episode (the paper's 300)")
    parser.add_argument("--seed", type=int, default=12345, help="env seed of the episodes")
    parser.add_argument("--num-envs", type=int, default=64, help="envs stepped together (sets which draws)")
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--learned", default="results/warehouse/marl_warehouse/seed0/metrics.json")
    parser.add_argument("--out", default="results/warehouse/team_yardstick.json")
    parser.add_argument(
        "--reevaluate",
        action="store_true",
        help="also run the learned agents (model.pt beside --learned) on this script's episodes",
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    world, ldgba = Warehouse(), warehouse_automaton()
    start = time.perf_counter()
    oracle = JointOracle(world, ldgba, gamma=args.gamma, reward=REWARD, reward_mode=REWARD_MODE)
    solve = time.perf_counter() - start
    exact = oracle.expected(args.steps)
    print(
        f"joint oracle: {oracle.num_joint_states:,} joint states, {oracle.iterations} sweeps in {solve:.1f} s; "
        f"exact boxes delivered {exact['delivered'][0]:.2f} / {exact['delivered'][1]:.2f}, "
        f"team return {exact['return_mean']:.2f}"
    )

    def run(policy) -> tuple[dict, float]:
        env = make_warehouse_env(
            args.num_envs, world=world, task=ldgba, reward=REWARD, reward_mode=REWARD_MODE, max_steps=args.steps
        )
        start = time.perf_counter()
        out = evaluate_agents(env, policy, episodes=args.episodes, steps=args.steps, seed=args.seed, oracle=exact)
        return out, time.perf_counter() - start

    team = Concentration(TeamBeliefPolicy(oracle), oracle)
    yardstick, seconds = run(team)
    belief = team.summary()
    oracle_mc, oracle_seconds = run(oracle.policy())
    n = args.episodes
    print(f"{n} episodes of {args.steps} steps, env seed {args.seed} over {args.num_envs} envs:")
    for name, out, took in (("team yardstick", yardstick, seconds), ("joint oracle policy", oracle_mc, oracle_seconds)):
        print(
            f"  {name}: boxes delivered {_per_agent(out, n)}, team return {out['return_mean']:.2f} ± "
            f"{out['return_std'] / math.sqrt(n):.2f}, ratio to the oracle {out['ratio_to_oracle']:.3f} "
            f"(delivered {out['delivered_ratio']:.3f}), collisions {out['collisions']}, trap rate "
            f"{out['trap_rate']:g}, {took:.1f} s"
        )
    print(
        f"  team belief over {belief['steps_seen']:,} steps: mean max probability {belief['mean_max_prob']:.4f} "
        f"(cell pair {belief['mean_max_pair_prob']:.4f}, boxes and automata {belief['mean_max_column_prob']:.4f}), "
        f"one state {belief['single_state']:.3f} of steps, "
        f"max >= 0.99 {belief['max_prob_at_least_0.99']:.3f}, mean support {belief['mean_support']:.2f} states, "
        f"mode = true state {belief['mode_is_true_state']:.3f}, mean probability of the true state "
        f"{belief['true_state_prob']:.4f}"
    )

    learned = None
    path = Path(args.learned) if args.learned else None
    if path is not None and path.exists():
        record = json.loads(path.read_text())
        final = record["final"]
        learned = {
            "metrics": str(path),
            "eval": record.get("config", {}).get("eval"),
            **{k: final[k] for k in ("delivered", "delivered_std", "return_mean", "episodes", "steps")},
        }
        line = f"  learned ({path}): boxes delivered {_per_agent(final, final['episodes'])}"
        if final["steps"] == args.steps:
            learned |= {
                "ratio_to_oracle": final["return_mean"] / exact["return_mean"],
                "delivered_ratio": sum(final["delivered"]) / sum(exact["delivered"]),
                "ratio_to_yardstick": final["return_mean"] / yardstick["return_mean"],
                "delivered_ratio_to_yardstick": sum(final["delivered"]) / sum(yardstick["delivered"]),
            }
            line += (
                f", team return {final['return_mean']:.2f}; to the joint oracle {learned['ratio_to_oracle']:.3f} "
                f"(delivered {learned['delivered_ratio']:.3f}); to the team yardstick "
                f"{learned['ratio_to_yardstick']:.3f} (delivered {learned['delivered_ratio_to_yardstick']:.3f})"
            )
        else:
            line += f" over {final['steps']} steps, not {args.steps}: no ratios"
        print(line)
        if args.reevaluate:
            again, took = _reevaluate(record, path.parent / "model.pt", world, ldgba, exact, args)
            learned["reevaluated"] = _scored(again, took) | {
                "ratio_to_yardstick": again["return_mean"] / yardstick["return_mean"],
                "delivered_ratio_to_yardstick": sum(again["delivered"]) / sum(yardstick["delivered"]),
            }
            print(
                f"  learned, run again on these episodes: boxes delivered {_per_agent(again, n)}, team return "
                f"{again['return_mean']:.2f}; to the joint oracle {again['ratio_to_oracle']:.3f} (delivered "
                f"{again['delivered_ratio']:.3f}); to the team yardstick "
                f"{learned['reevaluated']['ratio_to_yardstick']:.3f} (delivered "
                f"{learned['reevaluated']['delivered_ratio_to_yardstick']:.3f}), {took:.1f} s"
            )
    elif path is not None:
        print(f"  no learned metrics at {path}: the learned row is left out")

    result = {
        "meta": {
            "episodes": args.episodes,
            "steps": args.steps,
            "seed": args.seed,
            "num_envs": args.num_envs,
            "gamma": args.gamma,
            "reward": REWARD,
            "reward_mode": REWARD_MODE,
            "threads": torch.get_num_threads(),
            "joint_states": oracle.num_joint_states,
            "oracle_sweeps": oracle.iterations,
            "oracle_seconds": round(solve, 2),
        },
        "oracle_exact": {"delivered": exact["delivered"], "return_mean": exact["return_mean"]},
        "team_yardstick": _scored(yardstick, seconds) | {"belief": belief},
        "joint_oracle_policy": _scored(oracle_mc, oracle_seconds),
        "learned": learned,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"written to {out}")


if __name__ == "__main__":
    main()
