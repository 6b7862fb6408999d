"""The README results table from the runs of ``benchmarks/paper_grid.sh``, and the artefacts kept in results/.

Usage:
    python benchmarks/results_table.py [--runs runs/grid] [--copy results/dqn]

Reads ``<runs>/<experiment>/seed<k>/metrics.json`` (written by ``recipes/dqn.py``) and prints one row per
experiment: our final greedy mean accumulated reward per episode (mean ± sd over seeds, ``final``
evaluation: 256 fixed-seed episodes of the paper's length), its ratio to the oracle, the same training
curve number the paper reports (mean of the last 100 points of its curves of the ε-greedy training
episodes: single episodes for go-to-goal, 10-episode averages for the tasks), the paper's number, the
oracle's, the frames and wall time of a run, and its command. With ``--copy`` the metrics of every seed,
the lowest seed's figures, and a go-to-goal comparison figure (the three networks' training curves, averaged
over seeds, on one axes) are written there. Office runs are left to ``benchmarks/office_results.py``.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from torchrl_ltl.envs import PAPER_GRIDWORLDS
from torchrl_ltl.evaluation.plots import paper_score, plot_reward_curves
from torchrl_ltl.training import reproduce_command

CONFIG_DIR = Path(__file__).resolve().parents[1] / "recipes" / "config"

#: Row order and what the row is, as in the paper's tables.
ROWS = {
    "goal_lstm": "go-to-goal, LSTM",
    "goal_cnn": "go-to-goal, CNN",
    "goal_mlp": "go-to-goal, MLP (paper: DNN)",
    "task1_authors": "Task 1, authors' automaton, random ε-jumps",
    "task1_spot": "Task 1, Spot LDGBA",
    "task2_static_q": "Task 2 static, q history",
    "task2_static_label": "Task 2 static, label history",
    "task2_dynamic_q": "Task 2 dynamic (suppress), q history",
    "task2_dynamic_label": "Task 2 dynamic (suppress), label history",
    "task2_static_q_spot": "Task 2 static, q history, Spot LDGBA (frontier)",
    "task2_dynamic_swap_q": "Task 2 dynamic (swap), q history",
}


def _mean_sd(values: list[float], fmt: str = "{:,.0f}") -> str:
    if not values:
        return "-"
    if len(values) == 1:
        return fmt.format(values[0])
    return f"{fmt.format(np.mean(values))} ± {fmt.format(np.std(values, ddof=1))}"


def load(runs: Path) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for path in sorted(runs.glob("*/seed*/metrics.json")):
        if path.parent.parent.name.startswith("office_"):  # benchmarks/office_results.py reports those
            continue
        out.setdefault(path.parent.parent.name, []).append(json.loads(path.read_text()))
    for metrics in out.values():
        metrics.sort(key=lambda m: m["seed"])
    return out


def paper_curve_score(metrics: dict) -> float:
    """The paper's statistic of a run's training returns, as ``recipes/dqn.py`` computes it now (recomputed
    because go-to-goal runs made before ``PaperSetting.curve_block`` stored 10-episode means).
    """
    block = PAPER_GRIDWORLDS[metrics["config"]["env"]["world"]].curve_block
    return paper_score(metrics["episode_returns"], block=block)


def command(metrics: dict) -> str:
    """The run's command: its experiment file and every setting it ran with that the file does not give."""
    return f"`{reproduce_command(metrics['config'], config_dir=CONFIG_DIR)}`"


def table(runs: dict[str, list[dict]]) -> str:
    lines = [
        "| run | ours: greedy reward / episode | ratio to oracle | ours: training curve, paper's way | paper | "
        "oracle | seeds | frames | wall time / run | command |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in [*ROWS, *sorted(set(runs) - set(ROWS))]:
        if name not in runs:
            continue
        metrics = runs[name]
        final = [m["final"]["return_mean"] for m in metrics]
        ratio = [m["final"]["ratio_to_oracle"] for m in metrics]
        curve = [paper_curve_score(m) for m in metrics]
        seconds = [m["train_seconds"] for m in metrics]
        episodes = int(np.mean([m["episodes"] for m in metrics]))
        paper = metrics[0]["paper_result"]
        seeds = ",".join(str(m["seed"]) for m in metrics)
        lines.append(
            f"| {ROWS.get(name, name)} | {_mean_sd(final)} | {_mean_sd(ratio, '{:.3f}')} | "
            f"{_mean_sd(curve)} ({episodes:,} episodes) | {'-' if paper is None else f'{paper:,.0f}'} | "
            f"{metrics[0]['oracle_return']:,.0f} | {seeds} | {metrics[0]['frames'] / 1e6:.1f} M | "
            f"{_mean_sd(seconds)} s | {command(metrics[0])} |"
        )
    return "\n".join(lines)


def copy(runs_dir: Path, runs: dict[str, list[dict]], dest: Path) -> None:
    for name, metrics in runs.items():
        for m in metrics:
            target = dest / name / f"seed{m['seed']}"
            target.mkdir(parents=True, exist_ok=True)
            source = runs_dir / name / f"seed{m['seed']}"
            if source.resolve() == target.resolve():  # --runs results/dqn --copy results/dqn: only the figure
                continue
            shutil.copy(source / "metrics.json", target / "metrics.json")
            if m["seed"] == min(x["seed"] for x in metrics):
                for figure in ("reward_curve.png", "path.png"):
                    if (source / figure).exists():
                        shutil.copy(source / figure, target / figure)
    goal_runs = [n for n in ("goal_lstm", "goal_cnn", "goal_mlp") if n in runs]
    if goal_runs:
        label = {n: ROWS[n].split(", ")[1] for n in goal_runs}  # "LSTM", "CNN", "MLP (paper: DNN)"
        seeds = sorted({len(runs[n]) for n in goal_runs})
        figure = plot_reward_curves(
            {label[n]: _seed_mean(runs[n]) for n in goal_runs},
            oracle=runs[goal_runs[0]][0]["oracle_return"],
            paper={label[n]: runs[n][0]["paper_result"] for n in goal_runs},
            block=10,
            sma=10,  # 1,000 episodes are 100 points: SMA-50 would hide the first half
            title=f"go-to-goal, mean of {'/'.join(map(str, seeds))} seeds: 10-episode means, SMA-10",
        )
        figure.savefig(dest / "goal_comparison.png", dpi=120)


def _seed_mean(metrics: list[dict]) -> list[float]:
    """Episode-wise mean of the seeds' training returns (over the episodes every seed has)."""
    length = min(len(m["episode_returns"]) for m in metrics)
    return np.mean([m["episode_returns"][:length] for m in metrics], axis=0).tolist()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="runs/grid", help="folder of the grid runs")
    parser.add_argument("--copy", default=None, help="copy metrics and figures there (e.g. results/dqn)")
    args = parser.parse_args()
    runs_dir = Path(args.runs)
    runs = load(runs_dir)
    print(table(runs))
    if args.copy:
        copy(runs_dir, runs, Path(args.copy))


if __name__ == "__main__":
    main()
