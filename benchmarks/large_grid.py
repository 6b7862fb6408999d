"""Large grid worlds on sparse tables: build time and peak memory, product-env steps/s, oracle time.

Usage:
    python benchmarks/large_grid.py [--sizes 300 1000] [--batch 4096] [--steps 300] [--rounds 3]
                                    [--oracle-size 300] [--out results/large_grid.json]

Each figure comes from a fresh subprocess, so its peak resident memory (``ru_maxrss``) is its own:

* build: ``GridWorld`` of an ``n`` x ``n`` open map (``a`` top left, ``b`` bottom right, a trap ``c`` in the
  middle, one wall), sparse tables and coordinate features chosen automatically; the time of the constructor,
  the peak RSS of the process and the peak minus the RSS before the build (imports alone hold ~0.4 GB).
* steps/s: ``make_product_env`` (task ``GF(a & F b) & G !c`` via ``LDGBA.from_ltl``, ObservationWindow(5),
  q history (3)) at ``--batch`` envs on one thread, ``step_and_maybe_reset`` with random actions, on the
  largest map and on the paper's 10 x 10 ``task_dynamic`` map with the same task as the same-run baseline
  (as the paper has it, one-hot features F = 20, and with the large map's coordinate features F = 2, which
  isolates the map's size); the runs alternate for ``--rounds`` rounds and the medians are reported.
* oracle: value iteration (``Oracle``, default gamma) on the ``--oracle-size`` map.

Writes the figures as JSON to ``--out`` (with the load average before and after) and prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

TASK = "GF(a & F b) & G !c"
WINDOW = 5


def large_map(n: int) -> str:
    """An ``n`` x ``n`` map: 5 x 5 regions ``a`` (top left) and ``b`` (bottom right), a 5 x 5 trap ``c`` in the
    middle, and a wall of obstacles along a third of row ``n // 3``."""
    rows = [["."] * n for _ in range(n)]
    for r in range(5):
        for c in range(5):
            rows[1 + r][1 + c] = "a"
            rows[n - 2 - r][n - 2 - c] = "b"
            rows[n // 2 + r][n // 2 + c] = "c"
    for c in range(n // 3, 2 * n // 3):
        rows[n // 3][c] = "B"
    return "\n".join("".join(row) for row in rows)


def _world(n: int, coordinates: bool = False):
    from torchrl_ltl.envs import Cell, GridWorld, paper_gridworld

    if n == 10:
        model = paper_gridworld("task_dynamic")
        if not coordinates:
            return model
        # The same map, legend and start with the large maps' 2 coordinate features instead of 20 one-hot ones.
        grid = model.metadata["grid"]
        grid_map = "\n".join(grid.grid)
        return GridWorld(grid_map, grid.legend, start=grid.start, aps=grid.aps, features="coordinates").model
    return GridWorld(large_map(n), {"a": Cell("a"), "b": Cell("b"), "c": Cell("c", trap=True)}).model


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux


def child_build(n: int) -> dict:
    import torch

    from torchrl_ltl.envs import Cell, GridWorld

    torch.set_num_threads(1)
    grid = large_map(n)
    before = _rss_mb()
    start = time.perf_counter()
    world = GridWorld(grid, {"a": Cell("a"), "b": Cell("b"), "c": Cell("c", trap=True)})
    seconds = time.perf_counter() - start
    model = world.model
    table_bytes = model.sparse_transitions().nbytes + model.sparse_observations().nbytes
    return {
        "size": n,
        "states": model.num_states,
        "tables": world.tables,
        "features": world.features,
        "num_features": model.num_features,
        "build_s": seconds,
        "peak_rss_mb": _rss_mb(),
        "rss_before_build_mb": before,
        "table_mb": table_bytes / 2**20,
    }


def child_steps(n: int, batch: int, steps: int, coordinates: int) -> dict:
    import torch

    from torchrl_ltl.envs import make_product_env

    torch.set_num_threads(1)
    model = _world(n, bool(coordinates))
    start = time.perf_counter()
    env = make_product_env(model, TASK, num_envs=batch, max_steps=600, obs_window=WINDOW, seed=0)
    env_build = time.perf_counter() - start
    generator = torch.Generator().manual_seed(0)
    actions = torch.randint(model.num_actions, (steps + 20, batch), generator=generator)
    carry = env.reset()
    for t in range(20):
        carry["action"] = actions[t]
        _, carry = env.step_and_maybe_reset(carry)
    start = time.perf_counter()
    for t in range(20, steps + 20):
        carry["action"] = actions[t]
        _, carry = env.step_and_maybe_reset(carry)
    seconds = time.perf_counter() - start
    return {
        "size": n,
        "states": model.num_states,
        "batch": batch,
        "features": model.num_features,
        "steps_per_s": batch * steps / seconds,
        "env_build_s": env_build,
        "peak_rss_mb": _rss_mb(),
    }


def child_oracle(n: int) -> dict:
    import torch

    from torchrl_ltl.evaluation import Oracle

    torch.set_num_threads(1)
    model = _world(n)
    start = time.perf_counter()
    oracle = Oracle(model, TASK)
    seconds = time.perf_counter() - start
    return {
        "size": n,
        "states": model.num_states,
        "product_states": model.num_states * oracle.tables.num_states,
        "iterations": oracle.iterations,
        "oracle_s": seconds,
        "initial_value": oracle.initial_value(),
        "peak_rss_mb": _rss_mb(),
    }


def run_child(*args: str) -> dict:
    """One measurement in a fresh interpreter; its last stdout line is the JSON result."""
    done = subprocess.run(
        [sys.executable, __file__, "--child", *args], check=True, capture_output=True, text=True, env=os.environ
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[300, 1000], help="map sides to build")
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=300, help="timed env steps per round")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds of the step timings")
    parser.add_argument("--oracle-size", type=int, default=300)
    parser.add_argument("--out", type=Path, default=Path("results/large_grid.json"))
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        kind, *rest = args.child
        fn = {"build": child_build, "steps": child_steps, "oracle": child_oracle}[kind]
        print(json.dumps(fn(*map(int, rest))))
        return

    from tqdm import tqdm

    load_before = os.getloadavg()
    largest = max(args.sizes)
    jobs = [("build", n) for n in args.sizes]
    # "paper": the 10 x 10 map as the paper has it (one-hot, F = 20); "paper_xy": with the large maps' features.
    stepped = {"paper": (10, 0), "paper_xy": (10, 1), "large": (largest, 1)}
    for _ in range(args.rounds):
        jobs += [("steps", name) for name in stepped]
    jobs.append(("oracle", args.oracle_size))
    builds, steps, oracle = [], {name: [] for name in stepped}, None
    for kind, what in tqdm(jobs, desc="measurements (one subprocess each)"):
        if kind == "build":
            builds.append(run_child("build", str(what)))
        elif kind == "steps":
            n, coordinates = stepped[what]
            steps[what].append(run_child("steps", str(n), str(args.batch), str(args.steps), str(coordinates)))
        else:
            oracle = run_child("oracle", str(what))
    rates = {n: statistics.median(r["steps_per_s"] for r in runs) for n, runs in steps.items()}
    result = {
        "command": "python benchmarks/large_grid.py " + " ".join(sys.argv[1:]),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "threads": 1},
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "task": TASK,
        "builds": builds,
        "steps": {
            "batch": args.batch,
            "runs": steps,
            "median_steps_per_s": rates,
            "ratio_large_to_paper": rates["large"] / rates["paper"],
            "ratio_large_to_paper_xy": rates["large"] / rates["paper_xy"],
        },
        "oracle": oracle,
    }
    import torch

    result["machine"]["torch"] = torch.__version__
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")

    print(
        f"\nLarge grid worlds (one thread; load average {load_before[0]:.2f} before, {os.getloadavg()[0]:.2f} after)\n"
    )
    print("| map | states | tables | features | build (s) | peak RSS (MB) | RSS before build (MB) |")
    print("|---|---:|---|---|---:|---:|---:|")
    for b in builds:
        print(
            f"| {b['size']}x{b['size']} | {b['states']:,} | {b['tables']} | {b['features']} (F={b['num_features']}) "
            f"| {b['build_s']:.2f} | {b['peak_rss_mb']:,.0f} | {b['rss_before_build_mb']:,.0f} |"
        )
    print(
        f"\nProduct env ({TASK}, window {WINDOW}, q history 3), batch {args.batch}, medians of {args.rounds} rounds\n"
    )
    print("| map | states | F | env-steps/s | ratio to paper 10x10 | env build (s) | peak RSS (MB) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    titles = {"paper": "paper task_dynamic 10x10", "paper_xy": "paper task_dynamic 10x10, coordinates"}
    for name, runs in steps.items():
        first = runs[0]
        print(
            f"| {titles.get(name, f'{largest}x{largest}')} | {first['states']:,} | {first['features']} | "
            f"{rates[name]:,.0f} | {rates[name] / rates['paper']:.2f} | {first['env_build_s']:.2f} | "
            f"{first['peak_rss_mb']:,.0f} |"
        )
    o = oracle
    print(f"\nOracle on {o['size']}x{o['size']}: {o['product_states']:,} product states, {o['iterations']} sweeps, ")
    print(f"{o['oracle_s']:.1f} s, peak RSS {o['peak_rss_mb']:,.0f} MB; written to {args.out}")


if __name__ == "__main__":
    main()
