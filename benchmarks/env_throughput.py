"""Env-steps per second of PLPOMDPEnv and of the full product env, beside plain-torch loops, on one thread.

Usage:
    python benchmarks/env_throughput.py [--world task_dynamic] [--batches 1 64 1024 4096] [--seconds 1.0]

Columns (env-steps/s = rows x calls / s; each figure is the median of --repeats timings):
    plain loop      the world's draws (s' ~ T, o ~ Ω, label ~ P_L, features) on raw tensors, no TorchRL;
    env.step        PLPOMDPEnv.step on a fixed tensordict;
    step_and_reset  env.step_and_maybe_reset, what TorchRL collectors call (adds step_mdp and done checks);
    ratio           step_and_reset / plain loop.
The second table does the same for the full stack of make_product_env (LDGBAProduct with the authors' Task 2
automaton GF(a & F b) & G !c, ObservationWindow(5), AutomatonHistory(3)); its plain loop adds to the world's
draws the same automaton step (one lookup in the product tables), reward, sink and action mask, the window
shift and the q-history update, on raw tensors.
A third table compares ways to draw s' ~ T(s, a, ·) at the largest batch: the sparse inverse-CDF table
the env uses, torch.multinomial on the gathered rows, and a dense cumulative sum with searchsorted.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Sequence

import torch
from tqdm import tqdm

from torchrl_ltl.automata import authors_automaton, product_tables
from torchrl_ltl.envs import PLPOMDPEnv, make_product_env, paper_gridworld
from torchrl_ltl.envs._sampling import CategoricalTable, WorldSampler

WINDOW, HISTORY = 5, 3


def rates(fns: Sequence[Callable[[], object]], rows: int, seconds: float, repeats: int) -> list[float]:
    """Median env-steps/s of each of ``fns`` (one call = ``rows`` env-steps) over ``repeats`` timings.

    The timings of the functions are interleaved (one timing of each per round, ~``seconds`` per function
    in all), so a change of machine load hits every column alike and the ratios stay meaningful.
    """
    per_timing = []
    for fn in fns:
        for _ in range(20):
            fn()
        start, calls = time.perf_counter(), 0
        while time.perf_counter() - start < seconds / 10:
            fn()
            calls += 1
        per_timing.append(max(1, int(calls * 10 / repeats)))
    measured: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, count, out in zip(fns, per_timing, measured, strict=True):
            start = time.perf_counter()
            for _ in range(count):
                fn()
            out.append(rows * count / (time.perf_counter() - start))
    return [statistics.median(out) for out in measured]


def rate(fn: Callable[[], object], rows: int, seconds: float, repeats: int) -> float:
    """Median env-steps/s of one function (see :func:`rates`)."""
    return rates([fn], rows, seconds, repeats)[0]


def plain_loop(model, batch: int, generator: torch.Generator) -> Callable[[], None]:
    sampler = WorldSampler(model, "cpu")
    state = torch.zeros(batch, dtype=torch.long)
    action = torch.randint(model.num_actions, (batch,), generator=generator)

    def step() -> None:
        nonlocal state
        uniform = torch.rand((3, batch), generator=generator)
        state, observation, _, _ = sampler.step(state, action, uniform)
        sampler.features.index_select(0, observation)

    return step


def plain_product_loop(model, batch: int, generator: torch.Generator) -> Callable[[], None]:
    """The world's draws plus the product, window and history updates, on raw tensors."""
    sampler = WorldSampler(model, "cpu")
    tables = product_tables(authors_automaton("task2"))
    num_labels = tables.next.shape[1]
    step_next, step_reward = tables.next.reshape(-1), tables.reward.reshape(-1)
    step_accepting, sink = tables.accepting.reshape(-1), tables.sink
    mask_table = torch.ones(tables.num_states, model.num_actions, dtype=torch.bool)
    state = torch.zeros(batch, dtype=torch.long)
    z = torch.zeros(batch, dtype=torch.long)
    window = torch.zeros(batch, WINDOW, model.num_features)
    history = torch.full((batch, HISTORY), -1, dtype=torch.long)
    action = torch.randint(model.num_actions, (batch,), generator=generator)

    def step() -> None:
        nonlocal state, z, window, history
        uniform = torch.rand((3, batch), generator=generator)
        state, observation, label, _ = sampler.step(state, action, uniform)
        features = sampler.features.index_select(0, observation)
        index = z * num_labels + label
        z_next = step_next.index_select(0, index)
        reward = torch.zeros(batch, 1) + step_reward.index_select(0, index).unsqueeze(-1)
        step_accepting.index_select(0, index)
        sink.index_select(0, z_next)
        mask_table.index_select(0, z_next)
        window = torch.cat([window[:, 1:], features.unsqueeze(1)], 1)
        append = z_next != history[:, -1]
        history = torch.where(append.unsqueeze(-1), torch.cat([history[:, 1:], z_next.unsqueeze(-1)], -1), history)
        z = z_next
        del reward

    return step


def env_calls(model, batch: int, generator: torch.Generator, product: bool = False) -> tuple[Callable[[], None], ...]:
    if product:
        env = make_product_env(
            model, authors_automaton("task2"), num_envs=batch, max_steps=600, obs_window=WINDOW, seed=0
        )
    else:
        env = PLPOMDPEnv(model, num_envs=batch, max_steps=600, seed=0)
    td = env.reset()
    action = torch.randint(model.num_actions, (batch,), generator=generator)
    td["action"] = action

    def step() -> None:
        env.step(td)

    carry = env.reset()

    def step_and_reset() -> None:
        nonlocal carry
        carry["action"] = action
        _, carry = env.step_and_maybe_reset(carry)

    return step, step_and_reset


def samplers(model, batch: int, generator: torch.Generator) -> dict[str, Callable[[], object]]:
    flat = model.transitions.reshape(-1, model.num_states)
    table = CategoricalTable(flat)
    probs32 = flat.to(torch.float32)
    cdf = flat.cumsum(-1)
    cdf = (cdf / cdf[:, -1:]).to(torch.float32)
    rows = torch.randint(flat.shape[0], (batch,), generator=generator)
    return {
        "inverse-CDF table (env)": lambda: table.sample(rows, torch.rand(batch, generator=generator)),
        "torch.multinomial": lambda: torch.multinomial(probs32.index_select(0, rows), 1, generator=generator),
        "dense cumsum + searchsorted": lambda: torch.searchsorted(
            cdf.index_select(0, rows), torch.rand(batch, 1, generator=generator), right=True
        ).clamp_max_(model.num_states - 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="task_dynamic", help="paper_gridworld name")
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--seconds", type=float, default=1.0, help="time per measurement")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    model = paper_gridworld(args.world)
    generator = torch.Generator().manual_seed(0)

    tables = {False: [], True: []}
    for batch in tqdm(args.batches, desc="batch sizes"):
        for product, loop in ((False, plain_loop), (True, plain_product_loop)):
            step, step_and_reset = env_calls(model, batch, generator, product)
            fns = [loop(model, batch, generator), step, step_and_reset]
            tables[product].append((batch, *rates(fns, batch, args.seconds, args.repeats)))
    print(f"\npaper_gridworld({args.world!r}), {model.num_states} states, torch threads = {args.threads}")
    print(f"torch {torch.__version__}")
    titles = {
        False: "PLPOMDPEnv",
        True: f"make_product_env: Task 2 product, ObservationWindow({WINDOW}), AutomatonHistory({HISTORY})",
    }
    for product, results in tables.items():
        print(f"\n{titles[product]}\n")
        print("| batch | plain loop (steps/s) | env.step (steps/s) | step_and_reset (steps/s) | ratio |")
        print("|---:|---:|---:|---:|---:|")
        for batch, plain, step, both in results:
            print(f"| {batch} | {plain:,.0f} | {step:,.0f} | {both:,.0f} | {both / plain:.2f} |")

    batch = max(args.batches)
    table = f"{model.num_states * model.num_actions} rows of {model.num_states}"
    print(f"\nDrawing s' ~ T(s, a, ·) for a batch of {batch} (a table of {table})\n")
    print("| sampler | draws/s |")
    print("|---|---:|")
    for name, fn in samplers(model, batch, generator).items():
        print(f"| {name} | {rate(fn, batch, args.seconds, args.repeats):,.0f} |")


if __name__ == "__main__":
    main()
