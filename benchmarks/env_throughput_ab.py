"""Env-steps/s of make_product_env's full stack from two checkouts in one process, beside the plain-torch loop.

Usage:
    python benchmarks/env_throughput_ab.py --baseline PATH [--world task_dynamic] [--batch 4096] [--rounds 80]

``PATH`` is another checkout of the project (e.g. ``git worktree add --detach /tmp/main main``); its
``torchrl_ltl`` is imported under another name, beside the one on ``sys.path``. On a shared machine the load
changes faster than one run of env_throughput.py takes, so that two runs of it, one per checkout, can differ
by more than the change being measured. Here the plain product loop of env_throughput.py, this checkout's
stack and the baseline's stack take turns every ``--calls`` steps (tens of milliseconds), in alternating
order, and each figure is a median over the rounds: env-steps/s of each, each stack's ratio to the plain
loop, and the speed-up of this checkout over the baseline (median of the per-round ratios).
Both stacks are ``make_product_env`` with the authors' Task 2 automaton, ObservationWindow(5),
AutomatonHistory(3), driven by ``step_and_maybe_reset`` with the same actions (fixed or random, as in
env_throughput.py).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import torch
from env_throughput import HISTORY, MAX_STEPS, WINDOW, WORKLOADS, _actions, _load, plain_product_loop

import torchrl_ltl


def import_checkout(root: Path, alias: str) -> ModuleType:
    """The ``torchrl_ltl`` package of the checkout ``root``, imported as ``alias`` (its imports are relative)."""
    package = root / "torchrl_ltl"
    spec = importlib.util.spec_from_file_location(
        alias, package / "__init__.py", submodule_search_locations=[str(package)]
    )
    if spec is None or not (package / "__init__.py").is_file():
        raise SystemExit(f"--baseline {root}: no torchrl_ltl package there; pass the root of a checkout.")
    module = importlib.util.module_from_spec(spec)
    sys.modules[alias] = module
    spec.loader.exec_module(module)
    return module


def stack_step(library: ModuleType, world: str, batch: int, random_actions: bool) -> Callable[[], None]:
    """One ``step_and_maybe_reset`` of ``library``'s full product stack, carried on."""
    env = library.envs.make_product_env(
        library.envs.paper_gridworld(world),
        library.automata.authors_automaton("task2"),
        num_envs=batch,
        max_steps=MAX_STEPS,
        obs_window=WINDOW,
        history_size=HISTORY,
        seed=0,
    )
    return stepper(env, random_actions)


def stepper(env, random_actions: bool, actor=None) -> Callable[[], None]:
    """One ``step_and_maybe_reset`` of ``env``, carried on; the actions fixed, random or ``actor``'s."""
    actions = _actions(env.action_spec.space.n, env.batch_size[0], torch.Generator().manual_seed(1), random_actions)
    carry = env.reset()

    def step() -> None:
        nonlocal carry
        if actor is None:
            carry["action"] = actions()
        else:
            with torch.no_grad():
                actor(carry)
        _, carry = env.step_and_maybe_reset(carry)

    return step


def summarise(times: dict[str, list[float]], steps: int, new: str, old: str) -> tuple[dict, dict, float]:
    """Steps/s of each (``steps`` per round, median), ``new``'s and ``old``'s ratio to ``times["plain"]`` and
    ``new``'s speed-up over ``old`` (medians of the per-round ratios)."""
    rate = {name: steps / statistics.median(t) for name, t in times.items()}
    ratio = {
        name: statistics.median(p / t for p, t in zip(times["plain"], times[name], strict=True)) for name in (new, old)
    }
    speedup = statistics.median(o / n for o, n in zip(times[old], times[new], strict=True))
    return rate, ratio, speedup


def compare(fns: dict[str, Callable[[], None]], rounds: int, calls: int) -> dict[str, list[float]]:
    """Seconds of ``calls`` calls of each function per round; the order alternates from round to round."""
    for fn in fns.values():
        for _ in range(50):
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    names = list(fns)
    for r in range(rounds):
        for name in names if r % 2 == 0 else names[::-1]:
            fn = fns[name]
            start = time.perf_counter()
            for _ in range(calls):
                fn()
            times[name].append(time.perf_counter() - start)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", type=Path, required=True, help="root of the other checkout")
    parser.add_argument("--world", default="task_dynamic", help="paper_gridworld name")
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--rounds", type=int, default=80)
    parser.add_argument("--calls", type=int, default=12, help="steps of each per round")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    baseline = import_checkout(args.baseline.resolve(), "_baseline_torchrl_ltl")
    here = Path(torchrl_ltl.__file__).parent.parent
    load_before = os.getloadavg()
    model = torchrl_ltl.envs.paper_gridworld(args.world)
    rows = []
    for random_actions in (False, True):
        fns = {
            "plain": plain_product_loop(model, args.batch, torch.Generator().manual_seed(0), random_actions),
            "this": stack_step(torchrl_ltl, args.world, args.batch, random_actions),
            "baseline": stack_step(baseline, args.world, args.batch, random_actions),
        }
        times = compare(fns, args.rounds, args.calls)
        rate, ratio, speedup = summarise(times, args.batch * args.calls, "this", "baseline")
        rows.append((WORKLOADS[random_actions], rate, ratio, speedup))
    print(f"\nthis: {here}\nbaseline: {args.baseline}")
    print(f"paper_gridworld({args.world!r}), batch {args.batch}, {args.rounds} rounds of {args.calls} steps each")
    print(f"torch threads = {args.threads}; load average {_load(load_before)} before, {_load(os.getloadavg())} after\n")
    print("| actions | plain loop (steps/s) | this (steps/s) | baseline (steps/s) | this / plain | baseline / plain "
          "| this / baseline |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|")
    for workload, rate, ratio, speedup in rows:
        print(
            f"| {workload} | {rate['plain']:,.0f} | {rate['this']:,.0f} | {rate['baseline']:,.0f} "
            f"| {ratio['this']:.2f} | {ratio['baseline']:.2f} | {speedup:.3f} |"
        )


if __name__ == "__main__":
    main()
