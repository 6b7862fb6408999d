"""What an agent that sees only observations and its automaton state can reach: POMDP bounds beside the oracle.

Usage:
    python benchmarks/pomdp_yardstick.py [--only office_task1_1dir ...] [--episodes 256] [--points 1000]
        [--grid-points 400] [--iterations 300] [--out results/pomdp_yardstick.json]

Every ratio of the results tables divides by the fully observable oracle, which no partially observing agent
reaches. Here each run's product POMDP (world × LDGBA; the agent sees ``observation_index`` and its automaton
state, as the learner with a q history does, never the state or the label) gets:

* discounted values at the reset distribution (γ of the run, the learners' training objective):
  ``oracle`` (fully observable optimum, :class:`Oracle`), the upper bounds ``QMDP`` and ``FIB`` (fast
  informed bound) and the point-based lower bound ``PBVI`` (α-vectors over beliefs met by rollouts of the
  QMDP policy); optimal POMDP value ∈ [PBVI, FIB];
* the learner's metric for the policies of those bounds (a :class:`BeliefPolicy` tracking the exact
  belief): ``evaluate`` on the final evaluation's episodes (256 episodes, seed 54321, the paper's episode
  length; undiscounted return), its ratio to ``Oracle.expected`` (the denominator of ``ratio_to_oracle`` in
  the results tables) and the trap rate; and their mean discounted return on the same episodes. That one is
  truncated at the episode's end (``γ^steps`` of the value is missing: 5% at γ 0.99 and 300 steps), so it
  may fall a little below the PBVI value it would otherwise exceed.

``S×Z`` is the hidden part of the product: world states × extended automaton states. The warehouse is not
a PL-POMDP of one agent (two agents, boxes, collisions; each agent's POMDP depends on the partner's policy):
its row says so, and its yardstick is the team's, the exact belief over the joint product from both agents'
pooled percepts (``benchmarks/warehouse_yardstick.py``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from tqdm import tqdm

from torchrl_ltl.envs import OFFICE_TASKS, PLPOMDP, Warehouse, make_product_env, office_model, paper_gridworld
from torchrl_ltl.evaluation import (
    BeliefFilter,
    BeliefPolicy,
    Oracle,
    collect_beliefs,
    evaluate,
    fast_informed_bound,
    point_based_lower_bound,
    qmdp_bound,
)
from torchrl_ltl.training import EvalConfig

# The learners' final evaluation: the same episodes, so the yardstick and the learned scores compare.
_EVAL = EvalConfig()
FINAL_EPISODES, FINAL_SEED = _EVAL.final_episodes, _EVAL.final_seed


@dataclass(frozen=True)
class Run:
    name: str
    world: str
    task: str
    observation: str
    build: object  # () -> PLPOMDP
    grid: bool = False  # 92 states: fewer belief points (--grid-points), each backup costs ~30x an office one


def runs() -> list[Run]:
    out = []
    for task in ("task1", "task2"):
        for setting, short in (("four_direction", "4dir"), ("one_direction", "1dir")):
            out.append(
                Run(
                    f"office_{task}_{short}",
                    "office",
                    task,
                    setting,
                    lambda s=setting, t=task: office_model(s, task=t),
                )
            )
    out.append(Run("grid_task2", "paper grid", "task2", "noisy cell (0.9)", lambda: paper_gridworld("task"), True))
    return out


def discounted_return(env, policy, *, steps: int, gamma: float, seed: int) -> float:
    """Mean ``sum_t gamma^t r_t`` until done or ``steps`` moves (ε-steps discounted like moves, as by the oracle)."""
    with torch.random.fork_rng(devices=[]), set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        torch.manual_seed(seed)
        env.set_seed(seed)
        td = env.reset()
        n = td.batch_size.numel()
        total = torch.zeros(n, dtype=torch.float64)
        active = torch.ones(n, dtype=torch.bool)
        moves = torch.zeros(n, dtype=torch.long)
        for t in range(2 * steps + 1):
            td = env.step(policy(td))
            nxt = td["next"]
            total += gamma**t * nxt["reward"].reshape(n).double() * active
            moves += ~nxt["epsilon_step"].reshape(n)
            active &= ~nxt["done"].reshape(n) & (moves < steps)
            if not active.any():
                break
            td = step_mdp(td)
    return float(total.mean())


def measure(run: Run, args) -> dict:
    model: PLPOMDP = run.build()
    setting = model.metadata["paper"]
    formula = OFFICE_TASKS[run.task] if run.world == "office" else setting.tasks[run.task]
    gamma, steps = setting.gamma, setting.max_steps
    row = {"run": run.name, "world": run.world, "task": run.task, "observation": run.observation}
    row.update(formula=formula, gamma=gamma, steps=steps)
    t0 = time.perf_counter()
    belief = BeliefFilter(model, formula, reward=setting.reward, reward_mode=setting.reward_mode)
    oracle = Oracle(model, belief.ldgba, gamma=gamma, reward=setting.reward, reward_mode=setting.reward_mode)
    qmdp = qmdp_bound(belief, gamma, oracle=oracle)
    exact = oracle.expected(steps)
    t1 = time.perf_counter()
    fib, fib_info = fast_informed_bound(belief, gamma, progress=True)
    t2 = time.perf_counter()
    max_points = args.grid_points if run.grid else args.points
    points, z = collect_beliefs(belief, qmdp, episodes=64, steps=steps, max_points=max_points, seed=0)
    low, low_info = point_based_lower_bound(belief, points, z, gamma, iterations=args.iterations, progress=True)
    t3 = time.perf_counter()
    row.update(
        S=belief.num_states,
        Z=belief.num_z,
        SxZ=belief.num_states * belief.num_z,
        oracle_value=oracle.initial_value(),
        qmdp_value=qmdp.initial_value(belief),
        fib_value=fib.initial_value(belief),
        pbvi_value=low.initial_value(belief),
        fib_info=fib_info,
        pbvi_info=low_info,
        oracle_expected_return=exact["return_mean"],
        oracle_expected_trap_rate=exact["trap_rate"],
        seconds={"oracle_qmdp": t1 - t0, "fib": t2 - t1, "pbvi": t3 - t2},
    )
    for name, value in (("qmdp", qmdp), ("fib", fib), ("pbvi", low)):
        t = time.perf_counter()
        env = make_product_env(model, belief.ldgba, num_envs=args.episodes, reward=setting.reward,
                               reward_mode=setting.reward_mode, seed=FINAL_SEED)  # fmt: skip
        policy = BeliefPolicy(belief, value)
        out = evaluate(env, policy, episodes=args.episodes, steps=steps, seed=FINAL_SEED)
        out["ratio_to_oracle"] = out["return_mean"] / exact["return_mean"]
        out["discounted_return"] = discounted_return(env, policy, steps=steps, gamma=gamma, seed=FINAL_SEED)
        row[f"{name}_policy"] = out
        row["seconds"][f"{name}_policy_mc"] = time.perf_counter() - t
    return row


def warehouse_row() -> dict:
    cells = Warehouse().num_states
    return {
        "run": "warehouse",
        "world": "warehouse (two agents)",
        "skipped": (
            f"not a single-agent PL-POMDP: the joint product has {cells * (cells - 1):,} cell pairs × box and "
            "automaton states, and a belief over it per agent needs the partner's policy (each agent's POMDP "
            "alone is not defined without fixing the partner); the team's yardstick, QMDP on the exact belief "
            "from both agents' pooled percepts, is benchmarks/warehouse_yardstick.py."
        ),
    }


def table(rows: list[dict]) -> str:
    lines = [
        "| run | S×Z | oracle V0 | QMDP V0 | FIB V0 | PBVI V0 | oracle return | QMDP policy: return (ratio, trap) | "
        "FIB policy | PBVI policy | discounted MC QMDP / FIB / PBVI | s (VI, FIB, PBVI, MC) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "skipped" in r:
            lines.append(f"| {r['run']} | - | skipped: {r['skipped']} |" + " |" * 10)
            continue

        def mc(name: str, r: dict = r) -> str:
            p = r[f"{name}_policy"]
            se = p["return_std"] / math.sqrt(p["episodes"])
            return f"{p['return_mean']:,.1f} ± {se:,.1f} ({p['ratio_to_oracle']:.3f}, {p['trap_rate']:.3f})"

        sec = r["seconds"]
        mc_s = sum(v for k, v in sec.items() if k.endswith("_mc"))
        lines.append(
            f"| {r['run']} | {r['S']}×{r['Z']} = {r['SxZ']} | {r['oracle_value']:,.2f} | {r['qmdp_value']:,.2f} | "
            f"{r['fib_value']:,.2f} | {r['pbvi_value']:,.2f} | {r['oracle_expected_return']:,.1f} | {mc('qmdp')} | "
            f"{mc('fib')} | {mc('pbvi')} | "
            + " / ".join(f"{r[f'{n}_policy']['discounted_return']:,.1f}" for n in ("qmdp", "fib", "pbvi"))
            + f" | {sec['oracle_qmdp']:.1f}, {sec['fib']:.1f}, {sec['pbvi']:.1f}, {mc_s:.1f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="run names (default: all)")
    parser.add_argument("--episodes", type=int, default=FINAL_EPISODES, help="Monte Carlo episodes per policy")
    parser.add_argument("--points", type=int, default=1000, help="belief points of the point-based bound")
    parser.add_argument("--grid-points", type=int, default=400, help="belief points on the paper grid")
    parser.add_argument("--iterations", type=int, default=300, help="point-based iterations at most")
    parser.add_argument("--out", default="results/pomdp_yardstick.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    selected = [r for r in runs() if args.only is None or r.name in args.only]
    rows = [measure(run, args) for run in tqdm(selected, desc="runs")]
    if args.only is None or "warehouse" in args.only:
        rows.append(warehouse_row())
    print(table(rows))
    meta = {
        "command": "python benchmarks/pomdp_yardstick.py " + " ".join(sys.argv[1:]),
        "loadavg": os.getloadavg(),
        "torch_threads": 1,
        "episodes": args.episodes,
        "seed": FINAL_SEED,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
