"""Env-steps per second of PLPOMDPEnv and of the full product env, beside plain-torch loops, on one thread.

Usage:
    python benchmarks/env_throughput.py [--world task_dynamic] [--batches 1 64 1024 4096] [--seconds 1.0]

Two workloads per batch size: "fixed" actions (the same action of each row every step) and "random" actions
(fresh uniform actions every step, so on the Task 2 maps rows keep walking into the trap c and end).
Columns (env-steps/s = rows x calls / s; each figure is the median of --repeats timings):
    plain loop      the world's draws (s' ~ T, o ~ Ω, label ~ P_L, features) and the reset of the rows that end
                    (after max_steps), with the workload's actions, on raw tensors, no TorchRL;
    env.step        PLPOMDPEnv.step on one tensordict (no resets);
    step_and_reset  env.step_and_maybe_reset, what TorchRL collectors call (adds step_mdp and the partial resets);
    ratio           step_and_reset / plain loop;
    reset rows/step rows that end and are reset per step_and_maybe_reset (a separate, untimed run of 600 steps).
The second table does the same for the full stack of make_product_env (LDGBAProduct with the authors' Task 2
automaton GF(a & F b) & G !c, ObservationWindow(5), AutomatonHistory(3)); its plain loop adds to the world's
draws the same automaton step (one lookup in the product tables), reward, sink and action mask, the window
shift and the q-history update, and ends rows in the sink as the product does, resetting them (s0, q0, fresh
window and history) on raw tensors.
A third table compares ways to draw s' ~ T(s, a, ·) at the largest batch: the sparse inverse-CDF table
the env uses, torch.multinomial on the gathered rows, and a dense cumulative sum with searchsorted.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable, Sequence

import torch
from torchrl.envs import EnvBase
from tqdm import tqdm

from torchrl_ltl.automata import authors_automaton, product_tables
from torchrl_ltl.envs import PLPOMDPEnv, make_product_env, paper_gridworld
from torchrl_ltl.envs._sampling import CategoricalTable, WorldSampler

WINDOW, HISTORY, MAX_STEPS = 5, 3, 600
#: The two workloads: the same actions every step, or fresh uniform actions every step.
WORKLOADS = {False: "fixed", True: "random"}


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


def _actions(
    num_actions: int, batch: int, generator: torch.Generator, random_actions: bool
) -> Callable[[], torch.Tensor]:
    """Each call's actions: fresh uniform ones (``random_actions``) or the same ones every call."""
    if random_actions:
        return lambda: torch.randint(num_actions, (batch,), generator=generator)
    fixed = torch.randint(num_actions, (batch,), generator=generator)
    return lambda: fixed


def plain_loop(model, batch: int, generator: torch.Generator, random_actions: bool) -> Callable[[], None]:
    """The world's draws and the time limit's resets of the ending rows, on raw tensors."""
    sampler = WorldSampler(model, "cpu")
    actions = _actions(model.num_actions, batch, generator, random_actions)
    state, _, _ = sampler.reset(torch.rand((3, batch), generator=generator))
    steps = torch.zeros(batch, dtype=torch.long)

    def step() -> None:
        nonlocal state, steps
        uniform = torch.rand((3, batch), generator=generator)
        state, observation, _, _ = sampler.step(state, actions(), uniform)
        sampler.features.index_select(0, observation)
        steps = steps + 1
        done = steps >= MAX_STEPS
        if done.any():
            index = done.nonzero().squeeze(-1)
            fresh, observation, _ = sampler.reset(torch.rand((3, index.numel()), generator=generator))
            sampler.features.index_select(0, observation)
            state, steps = state.index_copy(0, index, fresh), steps.index_fill(0, index, 0)

    return step


def plain_product_loop(model, batch: int, generator: torch.Generator, random_actions: bool) -> Callable[[], None]:
    """The world's draws plus the product, window and history updates and the resets of ending rows (trap or
    time limit), on raw tensors."""
    sampler = WorldSampler(model, "cpu")
    tables = product_tables(authors_automaton("task2"))
    num_labels = tables.next.shape[1]
    step_next, step_reward = tables.next.reshape(-1), tables.reward.reshape(-1)
    step_accepting, sink, initial = tables.accepting.reshape(-1), tables.sink, tables.initial
    mask_table = torch.ones(tables.num_states, model.num_actions, dtype=torch.bool)
    actions = _actions(model.num_actions, batch, generator, random_actions)

    def start(count: int) -> tuple[torch.Tensor, ...]:
        state, observation, label = sampler.reset(torch.rand((3, count), generator=generator))
        z = initial.index_select(0, label)
        window = sampler.features.index_select(0, observation).unsqueeze(1).expand(-1, WINDOW, -1)
        history = torch.full((count, HISTORY), -1, dtype=torch.long)
        history[:, -1] = z
        mask_table.index_select(0, z)
        return state, z, window, history

    state, z, window, history = start(batch)
    window = window.clone()
    steps = torch.zeros(batch, dtype=torch.long)

    def step() -> None:
        nonlocal state, z, window, history, steps
        uniform = torch.rand((3, batch), generator=generator)
        state, observation, label, _ = sampler.step(state, actions(), uniform)
        features = sampler.features.index_select(0, observation)
        index = z * num_labels + label
        z_next = step_next.index_select(0, index)
        reward = torch.zeros(batch, 1) + step_reward.index_select(0, index).unsqueeze(-1)
        step_accepting.index_select(0, index)
        trapped = sink.index_select(0, z_next)
        mask_table.index_select(0, z_next)
        window = torch.cat([window[:, 1:], features.unsqueeze(1)], 1)
        append = z_next != history[:, -1]
        history = torch.where(append.unsqueeze(-1), torch.cat([history[:, 1:], z_next.unsqueeze(-1)], -1), history)
        steps = steps + 1
        z = z_next
        done = trapped | (steps >= MAX_STEPS)
        if done.any():
            rows = done.nonzero().squeeze(-1)
            fresh = start(rows.numel())
            state, z = state.index_copy(0, rows, fresh[0]), z.index_copy(0, rows, fresh[1])
            window, history = window.index_copy(0, rows, fresh[2]), history.index_copy(0, rows, fresh[3])
            steps = steps.index_fill(0, rows, 0)
        del reward

    return step


def make_env(model, batch: int, product: bool) -> EnvBase:
    if product:
        return make_product_env(
            model, authors_automaton("task2"), num_envs=batch, max_steps=MAX_STEPS, obs_window=WINDOW, seed=0
        )
    return PLPOMDPEnv(model, num_envs=batch, max_steps=MAX_STEPS, seed=0)


def env_calls(
    model, batch: int, generator: torch.Generator, product: bool, random_actions: bool
) -> tuple[Callable[[], None], ...]:
    """``env.step`` on one tensordict and ``env.step_and_maybe_reset`` carried on, both with the workload's actions.

    Each on its own env: ``env.step`` never resets, so on a shared env it would push every row's clock past
    ``max_steps`` and the other call would then reset the whole batch at once.
    """
    env, carried = make_env(model, batch, product), make_env(model, batch, product)
    actions = _actions(env.action_spec.space.n, batch, generator, random_actions)
    td = env.reset()

    def step() -> None:
        td["action"] = actions()
        env.step(td)

    carry = carried.reset()

    def step_and_reset() -> None:
        nonlocal carry
        carry["action"] = actions()
        _, carry = carried.step_and_maybe_reset(carry)

    return step, step_and_reset


def reset_rows_per_step(model, batch: int, product: bool, random_actions: bool, steps: int = 600) -> float:
    """Mean number of rows that end (and are reset) per ``step_and_maybe_reset``, past a warm-up of 100 steps."""
    env = make_env(model, batch, product)
    actions = _actions(env.action_spec.space.n, batch, torch.Generator().manual_seed(1), random_actions)
    carry, ended = env.reset(), 0
    for t in range(100 + steps):
        carry["action"] = actions()
        out, carry = env.step_and_maybe_reset(carry)
        if t >= 100:
            ended += int(out["next", "done"].sum())
    return ended / steps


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
    load_before = os.getloadavg()

    tables = {False: [], True: []}
    runs = [
        (batch, product, random_actions)
        for batch in args.batches
        for product in (False, True)
        for random_actions in (False, True)
    ]
    for batch, product, random_actions in tqdm(runs, desc="measurements"):
        loop = plain_product_loop if product else plain_loop
        step, step_and_reset = env_calls(model, batch, generator, product, random_actions)
        fns = [loop(model, batch, generator, random_actions), step, step_and_reset]
        measured = rates(fns, batch, args.seconds, args.repeats)
        ends = reset_rows_per_step(model, batch, product, random_actions)
        tables[product].append((batch, WORKLOADS[random_actions], *measured, ends))
    world = f"paper_gridworld({args.world!r}), {model.num_states} states"
    print(f"\n{world}, max_steps={MAX_STEPS}, torch threads = {args.threads}")
    load = f"{_load(load_before)} before, {_load(os.getloadavg())} after"
    print(f"torch {torch.__version__}; load average (1, 5, 15 min) {load}")
    titles = {
        False: "PLPOMDPEnv",
        True: f"make_product_env: Task 2 product, ObservationWindow({WINDOW}), AutomatonHistory({HISTORY})",
    }
    for product, results in tables.items():
        print(f"\n{titles[product]}\n")
        print(
            "| batch | actions | plain loop (steps/s) | env.step (steps/s) | step_and_reset (steps/s) | ratio "
            "| reset rows/step |"
        )
        print("|---:|---|---:|---:|---:|---:|---:|")
        for batch, workload, plain, step, both, ends in results:
            print(
                f"| {batch} | {workload} | {plain:,.0f} | {step:,.0f} | {both:,.0f} | {both / plain:.2f} | {ends:.1f} |"
            )

    batch = max(args.batches)
    table = f"{model.num_states * model.num_actions} rows of {model.num_states}"
    print(f"\nDrawing s' ~ T(s, a, ·) for a batch of {batch} (a table of {table})\n")
    print("| sampler | draws/s |")
    print("|---|---:|")
    for name, fn in samplers(model, batch, generator).items():
        print(f"| {name} | {rate(fn, batch, args.seconds, args.repeats):,.0f} |")


def _load(load: tuple[float, float, float]) -> str:
    return ", ".join(f"{x:.2f}" for x in load)


if __name__ == "__main__":
    main()
