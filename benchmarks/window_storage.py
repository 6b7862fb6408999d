"""What the float observation window costs the env: the full stack with it, and with a window of observation ids.

Usage:
    python benchmarks/window_storage.py [--world task_dynamic] [--batch 4096] [--rounds 80]

``make_product_env``'s window holds the features, float ``[N, 5, F]`` (1.6 MB at batch 4096 on the Task 2
map): each step writes a new one, and when rows end the reset writes another (the transition just returned
keeps its final window). ``make_product_env(..., window_of="observation_index")`` keeps a window of
observation ids instead, long ``[N, 5]``: the same information in a tenth of the bytes; the Q-network looks
the features up (``make_q_actor(..., observation_features=model.features)``: one gather of ``[N, 5, F]`` per
forward pass, which the policy pays instead of the env, while the replay buffer stores the ids). Both stacks
are ``make_product_env`` with the authors' Task 2 automaton, window 5, q history 3; they and
env_throughput.py's plain loop (float window) take turns every ``--calls`` steps (see
env_throughput_ab.py), figures are medians over the rounds. With ``--actor`` each step is also the greedy
dual-LSTM actor choosing the actions (``make_q_actor``, no grad), what a collector runs per step: the id
window's actor pays the feature lookup.
"""

from __future__ import annotations

import argparse
import os

import torch
from env_throughput import HISTORY, MAX_STEPS, WINDOW, WORKLOADS, _load, plain_product_loop
from env_throughput_ab import compare, stepper, summarise

from torchrl_ltl.automata import authors_automaton
from torchrl_ltl.envs import RowResetEnv, make_product_env, paper_gridworld
from torchrl_ltl.modules import make_q_actor


def stack(model, batch: int, window_of: str) -> RowResetEnv:
    return make_product_env(
        model,
        authors_automaton("task2"),
        num_envs=batch,
        max_steps=MAX_STEPS,
        obs_window=WINDOW,
        history_size=HISTORY,
        window_of=window_of,
        seed=0,
    )


def actor_of(env: RowResetEnv, model, window_of: str):
    torch.manual_seed(0)
    features = model.features if window_of == "observation_index" else None
    return make_q_actor("dual_lstm", env, observation_features=features)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="task_dynamic", help="paper_gridworld name")
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--rounds", type=int, default=80)
    parser.add_argument("--calls", type=int, default=12, help="steps of each per round")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--actor", action="store_true", help="the greedy dual-LSTM actor chooses the actions")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    model = paper_gridworld(args.world)
    load_before = os.getloadavg()
    rows = []
    for random_actions in (False,) if args.actor else (False, True):
        envs = {name: stack(model, args.batch, name) for name in ("observation", "observation_index")}
        actors = {name: actor_of(env, model, name) if args.actor else None for name, env in envs.items()}
        fns = {
            "plain": plain_product_loop(model, args.batch, torch.Generator().manual_seed(0), random_actions),
            "features": stepper(envs["observation"], random_actions, actors["observation"]),
            "ids": stepper(envs["observation_index"], random_actions, actors["observation_index"]),
        }
        times = compare(fns, args.rounds, args.calls)
        rate, ratio, gain = summarise(times, args.batch * args.calls, "ids", "features")
        rows.append(("greedy actor" if args.actor else WORKLOADS[random_actions], rate, ratio, gain))
    print(f"\npaper_gridworld({args.world!r}), batch {args.batch}, {args.rounds} rounds of {args.calls} steps each")
    print(f"torch threads = {args.threads}; load average {_load(load_before)} before, {_load(os.getloadavg())} after\n")
    print("| actions | plain loop (steps/s) | feature window (steps/s) | id window (steps/s) | features / plain "
          "| ids / plain | ids / features |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|")
    for workload, rate, ratio, gain in rows:
        print(
            f"| {workload} | {rate['plain']:,.0f} | {rate['features']:,.0f} | {rate['ids']:,.0f} "
            f"| {ratio['features']:.2f} | {ratio['ids']:.2f} | {gain:.3f} |"
        )


if __name__ == "__main__":
    main()
