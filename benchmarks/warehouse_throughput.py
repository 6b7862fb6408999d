"""Joint steps per second of the two-agent warehouse: the bare WarehouseEnv, the full make_warehouse_env stack,
and the stack with both agents' Q-networks choosing the actions, on one thread.

Usage:
    python benchmarks/warehouse_throughput.py [--batches 64 1024 4096] [--seconds 1.0]

One joint step moves both agents of one row (so agent-steps/s is twice the figure). Columns (medians of
--repeats interleaved timings, see env_throughput.rates):
    WarehouseEnv     WarehouseEnv.step_and_maybe_reset with fixed random actions;
    stack            the same through make_warehouse_env (per-agent LDGBAProduct, ObservationWindow(5),
                     AutomatonHistory(3), PartnerMessage);
    stack + actors   the stack, with AgentwisePolicy over two MessageDualLSTMQNet actors choosing the
                     actions (greedy, no grad), what a collector runs per step;
    ratio            stack / WarehouseEnv.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import torch
from env_throughput import rates
from tqdm import tqdm

from torchrl_ltl.envs import WarehouseEnv, make_warehouse_env
from torchrl_ltl.modules import AgentwisePolicy, make_agent_q_actors


def stepper(env, action: torch.Tensor | None, policy=None) -> Callable[[], None]:
    carry = env.reset()

    def step() -> None:
        nonlocal carry
        if policy is None:
            carry["agents", "action"] = action
        else:
            with torch.no_grad():
                policy(carry)
        _, carry = env.step_and_maybe_reset(carry)

    return step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batches", type=int, nargs="+", default=[64, 1024, 4096])
    parser.add_argument("--seconds", type=float, default=1.0, help="time per measurement")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rows = []
    for batch in tqdm(args.batches, desc="batch sizes"):
        action = torch.randint(5, (batch, 2))
        stack = make_warehouse_env(batch, seed=0)
        policy = AgentwisePolicy(make_agent_q_actors(stack))
        fns = [
            stepper(WarehouseEnv(batch, seed=0), action),
            stepper(stack, action),
            stepper(make_warehouse_env(batch, seed=0), None, policy),
        ]
        rows.append((batch, *rates(fns, batch, args.seconds, args.repeats)))
    print(f"\nwarehouse, 2 agents, torch {torch.__version__}, threads = {args.threads}\n")
    print("| batch | WarehouseEnv (joint steps/s) | stack (joint steps/s) | stack + actors (joint steps/s) | ratio |")
    print("|---:|---:|---:|---:|---:|")
    for batch, bare, full, acting in rows:
        print(f"| {batch} | {bare:,.0f} | {full:,.0f} | {acting:,.0f} | {full / bare:.2f} |")


if __name__ == "__main__":
    main()
