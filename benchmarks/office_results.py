"""The office runs of ``recipes/dqn.py`` against the oracle: the README table and the artefacts kept in results/.

Usage:
    python benchmarks/office_results.py [--runs runs/office] [--copy results/office] [--episodes 256]

Reads ``<runs>/<experiment>/seed<k>/`` (``metrics.json`` and ``model.pt`` of a finished run) and prints one
row per run. *learned*: the run's final greedy evaluation (``evaluate`` on 256 fixed-seed episodes of the
paper's 300 steps, ± its standard error) and its ``ratio_to_oracle``, the quotient with the oracle's exact
expected return (``Oracle.expected``). Then both policies on the same ``--episodes`` episodes (one env batch,
one seed): undiscounted return and trap rate by ``evaluate`` (the oracle's gap to its exact value is the
sampling error), and the mean *discounted* return (γ of the run) over the episode: the objective that DQN
and the oracle's value iteration optimise. The oracle maximises the discounted return, not the undiscounted
300-step sum: a learned policy can exceed it on the latter, but not, beyond sampling error, on the former.
*POMDP yardstick*: what a belief-tracking agent with the learner's information reaches, read from
``--yardstick`` (``benchmarks/pomdp_yardstick.py``): the best Monte Carlo return of its bound policies (QMDP,
fast informed bound, point-based) on the learner's metric, a concrete policy's score and so reachable; the
learned return divided by it is the *ratio to the yardstick*. With ``--copy`` each run's ``metrics.json``,
``reward_curve.png`` and ``model.pt`` are copied there. A run folder without ``model.pt`` gets its own final
evaluation only (``-`` in the same-episode columns).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import torch
from results_table import command
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_ltl.evaluation import Oracle, evaluate
from torchrl_ltl.modules import make_q_actor
from torchrl_ltl.training import DQNConfig, load_config, make_task_env, task_world, torch_threads

ROWS = {
    "office_task1_4dir": "Task 1, four directions",
    "office_task1_1dir": "Task 1, one direction",
    "office_task2_4dir": "Task 2, four directions",
    "office_task2_1dir": "Task 2, one direction",
}


def discounted_return(env, policy, *, steps: int, gamma: float, seed: int) -> float:
    """Mean over the env's rows of ``sum_t gamma^t r_t`` over one episode of at most ``steps`` steps."""
    with torch.random.fork_rng(devices=[]), set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        torch.manual_seed(seed)
        env.set_seed(seed)
        rollout = env.rollout(steps, policy, break_when_any_done=False)  # [N, T]; done rows restart
    reward = rollout["next", "reward"].squeeze(-1).double()
    done = rollout["next", "done"].squeeze(-1).long()
    in_episode = (done.cumsum(1) - done) == 0  # up to and including the first done of each row
    discount = gamma ** torch.arange(reward.shape[1], dtype=torch.float64)
    return float((reward * in_episode * discount).sum(1).mean())


def compare(run_dir: Path, episodes: int) -> dict:
    metrics = json.loads((run_dir / "metrics.json").read_text())
    cfg = load_config(metrics["config"], DQNConfig)  # the world and env builders the run trained with
    model, setting, ldgba = task_world(cfg.env)
    steps, gamma = cfg.env.max_steps or setting.max_steps, setting.gamma
    with torch_threads(1):
        oracle = Oracle(model, ldgba, gamma=gamma, reward=cfg.env.reward, reward_mode=str(cfg.env.reward_mode))
    exact = oracle.expected(steps)
    if not (run_dir / "model.pt").is_file():  # metrics only (e.g. results/office): the run's own evaluation
        return {"metrics": metrics, "exact": exact, "same": None, "discounted": None}
    env = make_task_env(cfg.env, model, ldgba, num_envs=episodes, max_steps=steps, seed=cfg.eval.seed,
                        memory=cfg.network.memory())  # fmt: skip
    actor = make_q_actor(str(cfg.network.kind), env, **cfg.network.sizes())
    actor.load_state_dict(torch.load(run_dir / "model.pt", weights_only=False)["actor"])
    policies = {"learned": actor, "oracle": oracle.policy()}
    same = {name: evaluate(env, policy, episodes=episodes, steps=steps, seed=cfg.eval.seed, oracle=oracle)
            for name, policy in policies.items()}  # fmt: skip
    discounted = {name: discounted_return(env, policy, steps=steps, gamma=gamma, seed=cfg.eval.seed)
                  for name, policy in policies.items()}  # fmt: skip
    return {"metrics": metrics, "exact": exact, "same": same, "discounted": discounted}


def yardsticks(path: Path) -> dict[str, tuple[str, dict]]:
    """Per run name, the best bound policy of ``benchmarks/pomdp_yardstick.py`` (its name, its evaluation)."""
    if not path.is_file():
        return {}
    best = {}
    for row in json.loads(path.read_text())["rows"]:
        policies = {k.removesuffix("_policy"): v for k, v in row.items() if k.endswith("_policy") and v}
        if policies:
            best[row["run"]] = max(policies.items(), key=lambda kv: kv[1]["return_mean"])
    return best


def table(results: dict[str, dict], yardstick: dict[str, tuple[str, dict]] | None = None) -> str:
    yardstick = yardstick or {}
    lines = [
        "| run | learned: greedy reward / episode | ratio to oracle | POMDP yardstick: reward (trap rate) | "
        "ratio to yardstick | same episodes: learned / oracle (Monte Carlo) | "
        "trap rate learned / oracle | discounted return learned / oracle | frames (episodes) | wall time | command |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        m, final, same, disc = r["metrics"], r["metrics"]["final"], r["same"], r["discounted"]
        se = final["return_std"] / final["episodes"] ** 0.5
        if same is None:
            compared = f"- | {final['trap_rate']:.3f} / {r['exact']['trap_rate']:.3f} (exact) | - | "
        else:
            compared = (
                f"{same['learned']['return_mean']:,.1f} / {same['oracle']['return_mean']:,.1f} | "
                f"{same['learned']['trap_rate']:.3f} / {same['oracle']['trap_rate']:.3f} | "
                f"{disc['learned']:,.1f} / {disc['oracle']:,.1f} | "
            )
        if name in yardstick:
            kind, bound = yardstick[name]
            reached = (
                f"{bound['return_mean']:,.1f} ({bound['trap_rate']:.3f}, {kind}) | "
                f"{final['return_mean'] / bound['return_mean']:.3f} | "
            )
        else:
            reached = "- | - | "
        lines.append(
            f"| {ROWS.get(name, name)} | {final['return_mean']:,.1f} ± {se:,.1f} | {final['ratio_to_oracle']:.3f} | "
            f"{reached}{compared}"
            f"{m['frames'] / 1e6:.1f} M ({m['episodes']:,}) | {m['train_seconds'] / 60:.0f} min | {command(m)} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="runs/office", help="folder of the office runs")
    parser.add_argument("--copy", default=None, help="copy metrics and reward curves there (e.g. results/office)")
    parser.add_argument("--episodes", type=int, default=256, help="episodes of the same-seed comparison")
    parser.add_argument("--seed", type=int, default=0, help="which seed folder of each run")
    parser.add_argument("--yardstick", type=Path, default=Path("results/pomdp_yardstick.json"),
                        help="benchmarks/pomdp_yardstick.py's output (the POMDP yardstick columns)")  # fmt: skip
    args = parser.parse_args()
    torch.set_num_threads(1)
    runs = Path(args.runs)
    names = [n for n in ROWS if (runs / n / f"seed{args.seed}" / "metrics.json").is_file()]
    results = {name: compare(runs / name / f"seed{args.seed}", args.episodes) for name in names}
    print(table(results, yardsticks(args.yardstick)))
    if args.copy:
        for name in names:
            target = Path(args.copy) / name / f"seed{args.seed}"
            target.mkdir(parents=True, exist_ok=True)
            for file in ("metrics.json", "reward_curve.png", "model.pt"):  # model.pt: about 40 kB, re-scorable
                source = runs / name / f"seed{args.seed}" / file
                if source.is_file() and source.resolve() != (target / file).resolve():
                    shutil.copy(source, target / file)


if __name__ == "__main__":
    main()
