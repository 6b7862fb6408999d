"""Frames and wall-clock seconds of the DQN recipe until the greedy policy reaches 0.9 of the oracle, and whether it
stays there.

Usage:
    python benchmarks/time_to_quality.py [--configs task2_static_q task2_static_label task2_static_q_spot]
        [--seeds 0 1 2 3 4] [--target 0.9] [--floor 0.8] [--threads 1] [--runs runs/time_to_quality]
        [--out results/time_to_quality] [--from-runs] [override ...]

Each (config, seed) runs ``recipes/dqn.py`` to its full length (the grid experiments: 409,600 frames with a
greedy evaluation of 32 fixed-seed episodes of the paper's length every 20,480 frames) into
``<runs>/<config>/seed<k>``; a run whose ``metrics.json`` is already there is read, not re-run (so an
interrupted benchmark continues, and ``--from-runs`` only summarises). The clock is the run's own: building
the envs, the oracle's value iteration and every evaluation count.

Per run: frames and seconds to the first evaluation with ``ratio_to_oracle >= target``, the lowest ratio of
the evaluations after it, and the final ratio: the recipe's final evaluation, 256 held-out episodes
(``eval.final_seed``) of the best evaluated policy. Per config: the median and worst frames and seconds, and
whether every seed kept every later evaluation ``>= floor`` and finished ``>= target``. Writes
``<out>.json`` after every run (with the machine's load average at each run's start and end: timings on a
busy machine are slower) and ``<out>.png`` (ratio against frames, one panel per config). Extra arguments
are Hydra overrides of every run (e.g. ``env.num_envs=128``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parents[1]
RECIPE = ROOT / "recipes" / "dqn.py"
CONFIGS = ["task2_static_q", "task2_static_label", "task2_static_q_spot"]


def run(args: argparse.Namespace, config: str, seed: int) -> dict:
    """The metrics of one run, training it unless its run folder already holds them."""
    run_dir = Path(args.runs) / config / f"seed{seed}"
    metrics_file = run_dir / "metrics.json"
    load = {"start": os.getloadavg()[0]}
    if not metrics_file.exists():
        if args.from_runs:
            raise SystemExit(f"{metrics_file} is missing: run without --from-runs to train it.")
        overrides = [f"seed={seed}", f"threads={args.threads}", f"run_dir={run_dir}", "logger.backend=none",
                     "logger.progress=false", "checkpoint.interval_frames=null", *args.overrides]  # fmt: skip
        subprocess.run([sys.executable, str(RECIPE), "--config-name", config, *overrides], check=True)
        load["end"] = os.getloadavg()[0]
        (run_dir / "load.json").write_text(json.dumps(load))
    metrics = json.loads(metrics_file.read_text())
    saved_load = run_dir / "load.json"
    return summarise(metrics, args.target, json.loads(saved_load.read_text()) if saved_load.exists() else None)


def summarise(metrics: dict, target: float, load: dict | None = None) -> dict:
    """One run's curve, its first evaluation reaching ``target``, the lowest after it and the final ratio."""
    curve = [(e["seconds"], e["frames"], e["ratio_to_oracle"]) for e in metrics["evaluations"]]
    first = next((i for i, (_, _, ratio) in enumerate(curve) if ratio >= target), None)
    final = metrics["final"] or {}
    return {
        "config": metrics["name"],
        "seed": metrics["seed"],
        "frames": None if first is None else curve[first][1],
        "seconds": None if first is None else curve[first][0],
        "min_after": None if first is None else min(ratio for _, _, ratio in curve[first:]),
        "final_ratio": final.get("ratio_to_oracle"),
        "final_episodes": final.get("episodes"),
        "eval_episodes": metrics["config"]["eval"]["episodes"],
        "final_policy": final.get("policy"),
        "final_policy_frames": final.get("policy_frames"),
        "final_last_ratio": (metrics.get("final_last") or final).get("ratio_to_oracle"),
        "final_trap_rate": final.get("trap_rate"),
        "run_frames": metrics["frames"],
        "run_seconds": metrics["train_seconds"],
        "oracle_return": metrics["oracle_return"],
        "load_average": load,
        "curve": curve,
    }


def config_summary(results: list[dict], target: float, floor: float) -> dict:
    reached = [r for r in results if r["frames"] is not None]
    frames, seconds = [r["frames"] for r in reached], [r["seconds"] for r in reached]
    return {
        "seeds": len(results),
        "reached": len(reached),
        "median_frames": float(np.median(frames)) if reached else None,
        "worst_frames": max(frames) if len(reached) == len(results) else None,
        "median_seconds": float(np.median(seconds)) if reached else None,
        "worst_seconds": max(seconds) if len(reached) == len(results) else None,
        "lowest_after": min((r["min_after"] for r in reached), default=None),
        "kept_floor": len(reached) == len(results) and all(r["min_after"] >= floor for r in reached),
        "lowest_final": min((r["final_ratio"] for r in results if r["final_ratio"] is not None), default=None),
        "all_final_reach_target": all(r["final_ratio"] is not None and r["final_ratio"] >= target for r in results),
    }


def plot(results: dict[str, list[dict]], target: float, floor: float) -> Figure:
    fig = Figure(figsize=(5 * len(results), 3.8), constrained_layout=True)
    axes = fig.subplots(1, len(results), squeeze=False)[0]
    for ax, (config, runs) in zip(axes, results.items(), strict=True):
        for i, result in enumerate(runs):
            _, frames, ratios = zip(*result["curve"], strict=True)
            ax.plot(np.array(frames) / 1e3, ratios, marker="o", ms=2.5, lw=1, color=f"C{i}",
                    label=f"seed {result['seed']}")  # fmt: skip
        ax.axhline(target, color="k", ls="--", lw=1, label=f"{target} x oracle")
        ax.axhline(floor, color="grey", ls=":", lw=1, label=f"floor {floor}")
        ax.set_xlabel("frames (thousands)")
        episodes = sorted({r["eval_episodes"] for r in runs})
        ax.set_ylabel(f"greedy ratio_to_oracle ({'/'.join(map(str, episodes))} episodes)")
        ax.set_ylim(0, 1.05)
        ax.set_title(config)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    return fig


def print_table(results: dict[str, list[dict]], summaries: dict[str, dict]) -> None:
    print("\n| config | seed | first >= target: frames | seconds | lowest after | final (256 held-out) | policy |")
    print("|---|---|---|---|---|---|---|")
    for config, runs in results.items():
        for r in runs:
            reached = r["frames"] is not None
            cells = (f"{r['frames']:,}", f"{r['seconds']:.0f}", f"{r['min_after']:.3f}") if reached else ("-",) * 3
            final = "-" if r["final_ratio"] is None else f"{r['final_ratio']:.3f}"
            policy = f"{r['final_policy']} ({r['final_policy_frames']:,})" if r["final_policy"] else "-"
            print(f"| {config} | {r['seed']} | {' | '.join(cells)} | {final} | {policy} |")
    for config, s in summaries.items():
        print(f"{config}: reached {s['reached']}/{s['seeds']}; median {s['median_frames']} frames, "
              f"{s['median_seconds']} s; worst {s['worst_frames']} frames; lowest after {s['lowest_after']}; "
              f"lowest final {s['lowest_final']}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=CONFIGS, help="experiment configs of recipes/dqn.py")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--target", type=float, default=0.9, help="ratio_to_oracle to reach")
    parser.add_argument("--floor", type=float, default=0.8, help="ratio every later evaluation should keep")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads of each run")
    parser.add_argument("--runs", default="runs/time_to_quality", help="run folders <runs>/<config>/seed<k>")
    parser.add_argument("--out", default="results/time_to_quality", help="write <out>.json and <out>.png")
    parser.add_argument("--from-runs", action="store_true", help="only summarise the runs already in --runs")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of every run")
    args = parser.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[dict]] = {config: [] for config in args.configs}
    for config in args.configs:
        for seed in args.seeds:
            results[config].append(run(args, config, seed))
            summaries = {c: config_summary(rs, args.target, args.floor) for c, rs in results.items() if rs}
            record = {"target": args.target, "floor": args.floor, "threads": args.threads, "cpus": os.cpu_count(),
                      "overrides": args.overrides, "summary": summaries, "results": results}  # fmt: skip
            out.with_suffix(".json").write_text(json.dumps(record, indent=1))
    print_table(results, summaries)
    plot(results, args.target, args.floor).savefig(out.with_suffix(".png"), dpi=120)


if __name__ == "__main__":
    main()
