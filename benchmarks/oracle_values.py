"""Exact optimum of every paper setting: the oracle's expected accumulated reward per episode.

Usage:
    python benchmarks/oracle_values.py [--all-modes] [--tol 1e-6]

For each run the world (``paper_gridworld`` / ``office_model``) and the task's LDGBA
(``LDGBA.from_ltl(formula, aps=model.aps)``; the authors' hand-written automaton where noted) give the
fully observable product MDP. Value iteration with the run's discount finds the optimal policy, then
:meth:`Oracle.expected` computes exactly, by dynamic programming over the episode's steps, what that policy
collects per episode from the reset distribution (no sampling). Reward 10 per rewarded automaton
transition; entering the rejecting sink ends the episode.

Columns:
    run             world and task; ``authors`` = the authors' hand-written automaton
    Q/sets/eps      automaton states, acceptance sets, ε-jumps
    mode            product reward mode (the one that rewards the task as the paper means it on this
                    automaton; ``--all-modes`` prints every mode)
    gamma, steps    discount of the value iteration, world moves per episode
    return          expected accumulated (undiscounted) reward per episode
    accepting       expected number of accepting transitions per episode
    trap            probability that an episode enters the rejecting sink
    sweeps          value-iteration sweeps to ``--tol``
    VI s, eval s    wall time of building the oracle (value iteration) and of the exact evaluation, one thread
    reference       an optimum computed independently from the authors' code, where there is one

The oracle sees the world state, so the two office observation settings share one optimum; what differs
is how much of it a learner that sees only observations can reach.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
from tqdm import tqdm

from torchrl_ltl.automata import LDGBA, REWARD_MODES, authors_automaton
from torchrl_ltl.envs import OFFICE_TASKS, PLPOMDP, office_model, paper_gridworld, paper_setting
from torchrl_ltl.evaluation import Oracle

GRID_TASKS = paper_setting("task").tasks


@dataclass(frozen=True)
class Run:
    name: str
    world: Callable[[], PLPOMDP]
    formula: str
    mode: str  # the reward mode that rewards the task as the paper means it
    gamma: float
    steps: int
    reference: float | None = None
    automaton: Callable[[tuple[str, ...]], LDGBA] | None = None  # default: LDGBA.from_ltl


def runs() -> list[Run]:
    goal, task = paper_setting("goal"), paper_setting("task")
    out = [
        Run("grid goal: GF b", lambda: paper_gridworld("goal"), "GF b", "accepting", goal.gamma, goal.max_steps, 4843),
        Run("grid Task 1", lambda: paper_gridworld("task"), GRID_TASKS["task1"], "accepting", task.gamma,
            task.max_steps, 5968),
        Run("grid Task 1, authors", lambda: paper_gridworld("task"), GRID_TASKS["task1"], "accepting",
            task.gamma, task.max_steps, 5968, automaton=lambda aps: authors_automaton("task1", aps)),
    ]  # fmt: skip
    task2_worlds = [
        ("static", lambda: paper_gridworld("task"), 383),
        ("suppress", lambda: paper_gridworld("task_dynamic", dynamic="suppress"), 377),
        ("swap", lambda: paper_gridworld("task_dynamic", dynamic="swap"), 1073),
    ]
    for events, world, reference in task2_worlds:
        out.append(Run(f"grid Task 2 {events}", world, GRID_TASKS["task2"], "frontier", task.gamma, task.max_steps,
                       reference))  # fmt: skip
        out.append(Run(f"grid Task 2 {events}, authors", world, GRID_TASKS["task2"], "accepting", task.gamma,
                       task.max_steps, reference, automaton=lambda aps: authors_automaton("task2", aps)))  # fmt: skip
    for setting, short in (("four_direction", "4-dir"), ("one_direction", "1-dir")):
        for task_name in OFFICE_TASKS:
            paper = office_model(setting, task=task_name).metadata["paper"]
            out.append(
                Run(f"office {short} {task_name.replace('task', 'Task ')}",
                    lambda setting=setting, task_name=task_name: office_model(setting, task=task_name),
                    paper.formula, paper.reward_mode, paper.gamma, paper.max_steps)
            )  # fmt: skip
    return out


def evaluate(run: Run, mode: str, tol: float) -> dict[str, object]:
    model = run.world()
    ldgba = (run.automaton or (lambda aps: LDGBA.from_ltl(run.formula, aps=aps)))(model.aps)
    start = time.perf_counter()
    oracle = Oracle(model, ldgba, gamma=run.gamma, reward=10.0, reward_mode=mode, tol=tol)
    built = time.perf_counter()
    metrics = oracle.expected(steps=run.steps)
    evaluated = time.perf_counter()
    return {
        "run": run.name,
        "Q/sets/eps": f"{ldgba.num_states}/{ldgba.num_sets}/{ldgba.num_eps}",
        "mode": mode,
        "gamma": f"{run.gamma:g}",
        "steps": str(run.steps),
        "return": f"{metrics['return_mean']:,.1f}",
        "accepting": f"{metrics['accepting_mean']:,.1f}",
        "trap": f"{metrics['trap_rate']:.4f}",
        "sweeps": str(oracle.iterations),
        "VI s": f"{built - start:.2f}",
        "eval s": f"{evaluated - built:.2f}",
        "reference": "" if run.reference is None or mode != run.mode else f"≈ {run.reference:,}",
    }


def markdown(rows: list[dict[str, object]]) -> str:
    columns = list(rows[0])
    widths = [max(len(c), *(len(str(r[c])) for r in rows)) for c in columns]
    line = "| " + " | ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)) + " |"
    rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    body = ["| " + " | ".join(str(r[c]).ljust(w) for c, w in zip(columns, widths, strict=True)) + " |" for r in rows]
    return "\n".join([line, rule, *body])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--all-modes", action="store_true", help="every reward mode, not only the task's")
    parser.add_argument("--tol", type=float, default=1e-6, help="value-iteration stopping tolerance")
    args = parser.parse_args()
    torch.set_num_threads(1)  # small tables: threads only add overhead, and timings stay comparable
    jobs = [(run, mode) for run in runs() for mode in (REWARD_MODES if args.all_modes else (run.mode,))]
    rows = [evaluate(run, mode, args.tol) for run, mode in tqdm(jobs, desc="oracle", unit="run")]
    print(markdown(rows))


if __name__ == "__main__":
    main()
