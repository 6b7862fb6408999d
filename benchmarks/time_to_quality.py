"""Wall-clock seconds of the DQN recipe until the greedy policy reaches a ratio to the oracle's optimum.

Usage:
    python benchmarks/time_to_quality.py [--config task2_static_q] [--seeds 0 1 2] [--target 0.9]
        [--threads 1] [--interval 100000] [--out results/time_to_quality] [override ...]

Each seed runs the command ``recipes/dqn.py`` with ``eval.stop_ratio=<target>``: greedy evaluations (32 fixed-seed
episodes of the paper's length) every ``--interval`` frames, stopping at the first one whose
``ratio_to_oracle`` (mean accumulated reward over the fully observable optimum) reaches the target, or at
the config's ``collector.total_frames``. The clock starts when the run starts: building the envs, the
oracle's value iteration and every evaluation count. After stopping, the recipe's final evaluation (256
episodes from the same evaluation seed) confirms the ratio the run stopped at; both are printed.

With ``--from-runs runs/grid`` nothing is trained: the curves of finished recipe runs
(``runs/grid/<config>/seed*/metrics.json``, e.g. from ``benchmarks/paper_grid.sh``, which evaluates every
150,000 frames and does not stop early) are summarised the same way.

Prints, per seed, the curve ``seconds, frames, ratio`` and then one summary line per seed; writes
``<out>.json`` (the curves and summaries) and ``<out>.png`` (ratio vs seconds). Extra arguments are Hydra
overrides of the recipe (e.g. ``env.num_envs=128``). Runs use ``threads`` torch threads (``--threads``,
default 1: on a shared 2-core machine a second intra-op thread slows these small ops down).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parents[1]
RECIPE = ROOT / "recipes" / "dqn.py"


def run_seed(args: argparse.Namespace, seed: int, run_dir: Path) -> dict:
    overrides = [
        f"seed={seed}",
        f"threads={args.threads}",
        f"run_dir={run_dir}",
        f"eval.interval_frames={args.interval}",
        f"eval.stop_ratio={args.target}",
        "logger.backend=none",
        "logger.progress=false",
        "checkpoint.interval_frames=null",
        "outputs.figures=false",
        *args.overrides,
    ]
    subprocess.run([sys.executable, str(RECIPE), "--config-name", args.config, *overrides], check=True)
    metrics = json.loads((run_dir / "metrics.json").read_text())
    return dict(summarise(metrics, args.target), overrides=overrides)


def summarise(metrics: dict, target: float) -> dict:
    """The ratio-vs-seconds curve of one run's metrics and the first evaluation reaching ``target``."""
    curve = [(e["seconds"], e["frames"], e["ratio_to_oracle"]) for e in metrics["evaluations"]]
    reached = next(((s, f, r) for s, f, r in curve if r >= target), None)
    final = metrics["final"] or {}
    return {
        "seed": metrics["seed"],
        "curve": curve,
        "reached": reached is not None,
        "seconds": None if reached is None else reached[0],
        "frames": None if reached is None else reached[1],
        "ratio": None if reached is None else reached[2],
        "confirmed_ratio": final.get("ratio_to_oracle"),
        "confirmed_episodes": final.get("episodes"),
        "oracle_return": metrics["oracle_return"],
        "eval_seconds": metrics["eval_seconds"],
        "final_frames": metrics["frames"],
    }


def plot(results: list[dict], target: float, title: str) -> Figure:
    fig = Figure(figsize=(7, 4), constrained_layout=True)
    ax = fig.add_subplot()
    for i, result in enumerate(results):
        seconds, _, ratios = zip(*result["curve"], strict=True) if result["curve"] else ((), (), ())
        ax.plot(seconds, ratios, marker="o", ms=3, color=f"C{i}", label=f"seed {result['seed']}")
    ax.axhline(target, color="k", ls="--", lw=1, label=f"target {target}")
    ax.axvline(600, color="grey", ls=":", lw=1, label="600 s goal")
    ax.set_xlabel("wall-clock seconds (setup, training and evaluations)")
    ax.set_ylabel("greedy ratio_to_oracle")
    ax.set_ylim(bottom=0)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="task2_static_q", help="experiment config of recipes/dqn.py")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--target", type=float, default=0.9, help="ratio_to_oracle to reach")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument("--interval", type=int, default=100_000, help="frames between evaluations")
    parser.add_argument("--out", default=None, help="write <out>.json and <out>.png")
    parser.add_argument("--from-runs", default=None, help="summarise finished runs <dir>/<config>/seed*/ instead")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of the recipe config")
    args = parser.parse_args()
    results = []
    if args.from_runs:
        paths = sorted(Path(args.from_runs, args.config).glob("seed*/metrics.json"))
        results = [summarise(json.loads(p.read_text()), args.target) for p in paths]
        results = [r for r in results if r["seed"] in args.seeds]
    else:
        with tempfile.TemporaryDirectory() as tmp:
            results = [run_seed(args, seed, Path(tmp) / f"seed{seed}") for seed in args.seeds]
    for result in results:
        print(f"\n{args.config} seed {result['seed']}: seconds, frames, ratio_to_oracle")
        for seconds, frames, ratio in result["curve"]:
            print(f"  {seconds:7.1f} {frames:>9,} {ratio:6.3f}")
    print(f"\n| seed | reached {args.target} | seconds | frames | ratio (32 ep.) | final ratio (256 ep.) |")
    print("|---|---|---|---|---|---|")
    for r in results:
        cells = (f"{r['seconds']:.0f}", f"{r['frames']:,}", f"{r['ratio']:.3f}") if r["reached"] else ("-",) * 3
        confirmed = "-" if r["confirmed_ratio"] is None else f"{r['confirmed_ratio']:.3f}"
        print(f"| {r['seed']} | {'yes' if r['reached'] else 'no'} | {' | '.join(cells)} | {confirmed} |")
    times = [r["seconds"] for r in results if r["reached"]]
    if times:
        mean, worst = np.mean(times), max(times)
        print(f"\nreached by {len(times)}/{len(results)} seeds; seconds mean {mean:.0f}, max {worst:.0f}")
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        summary = {"config": args.config, "target": args.target, "threads": args.threads, "results": results}
        out.with_suffix(".json").write_text(json.dumps(summary, indent=1))
        figure = plot(results, args.target, f"{args.config}: time to ratio {args.target}")
        figure.savefig(out.with_suffix(".png"), dpi=120)


if __name__ == "__main__":
    main()
