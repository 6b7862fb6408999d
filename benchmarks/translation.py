"""LTL -> LDGBA sizes and times against Owl's ``ltl2ldgba`` on its 785-formula corpus.

Usage:
    python benchmarks/translation.py [PATH] [--worst N] [--json OUT]

PATH is a JSON list of ``{"formula": ..., "properties": {"size": ...}}`` records (default: the copy in
``benchmarks/data``). Owl's ``size`` does not count a rejecting sink, so neither do we. Formulas longer
than ``IN_PROCESS_LENGTH`` are translated in a worker process: it is started (and its start-up timed and
printed on its own) before the per-formula times are taken, and so is the first translation in the process
(importing Spot). The per-formula comparison goes to OUT
(default ``results/translation.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

from tqdm import tqdm

from torchrl_ltl.automata import LDGBA, start_translation_worker

DEFAULT = Path(__file__).parent / "data" / "owl-ldgba-sizes.json"
OUT = Path(__file__).parent.parent / "results" / "translation.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", nargs="?", type=Path, default=DEFAULT, help="Owl size records (JSON)")
    parser.add_argument("--worst", type=int, default=10, help="list the N formulas furthest above Owl's size")
    parser.add_argument("--json", type=Path, default=OUT, help="where to write the per-formula comparison")
    args = parser.parse_args()
    records = json.loads(args.path.read_text())

    worker_seconds = start_translation_worker()
    # The first translation in a process imports Spot and our constructions: a user pays it once, like the
    # worker's start-up, so it is timed and printed on its own.
    start = time.perf_counter()
    LDGBA.from_ltl("true")
    first_seconds = time.perf_counter() - start
    rows, failures = [], []
    for record in tqdm(records, desc="translating", unit="formula"):
        formula, owl = record["formula"], record["properties"]["size"]
        start = time.perf_counter()
        try:
            aut = LDGBA.from_ltl(formula)
        except Exception as err:  # a benchmark reports every failure instead of stopping at the first
            failures.append((formula, repr(err)))
            continue
        seconds = time.perf_counter() - start
        size = aut.num_states - (aut.sink is not None)
        rows.append((formula, size, owl, seconds, aut.num_eps > 0))

    ours = sum(r[1] for r in rows)
    owl_total = sum(r[2] for r in rows)
    times = [r[3] for r in rows]
    larger = [r for r in rows if r[1] > r[2]]
    smaller = sum(r[1] < r[2] for r in rows)
    slowest = max(rows, key=lambda r: r[3])
    summary = {
        "formulas": len(records),
        "translated": len(rows),
        "failed": len(failures),
        "states_ours": ours,
        "states_owl": owl_total,
        "larger": len(larger),
        "smaller": smaller,
        "equal": len(rows) - len(larger) - smaller,
        "median_ms": statistics.median(times) * 1e3,
        "max_ms": max(times) * 1e3,
        "slowest": slowest[0],
        "worker_startup_ms": worker_seconds * 1e3,
        "first_translation_ms": first_seconds * 1e3,
        "load_average": os.getloadavg(),
    }
    print(f"formulas            : {len(records)} ({len(rows)} translated, {len(failures)} failed)")
    print(f"states, ours        : {ours:,} (rejecting sink not counted)")
    print(f"states, Owl         : {owl_total:,}")
    print(f"larger than Owl     : {len(larger)}   smaller: {smaller}   equal: {summary['equal']}")
    print(f"with ε-jumps        : {sum(r[4] for r in rows)}   deterministic: {sum(not r[4] for r in rows)}")
    print(f"translation time    : median {summary['median_ms']:.1f} ms, max {summary['max_ms']:.0f} ms")
    print(f"slowest             : {slowest[0]}")
    print(f"worker start-up     : {summary['worker_startup_ms']:.0f} ms (paid once, before the timed translations)")
    print(f"first translation   : {summary['first_translation_ms']:.0f} ms ('true': imports Spot; paid once, untimed)")
    load = " ".join(f"{x:.2f}" for x in summary["load_average"])
    print(f"load average        : {load} (1, 5, 15 min, after the run)")
    for formula, err in failures:
        print(f"FAILED {formula}: {err}")
    if args.worst and larger:
        print("furthest above Owl (ours / Owl):")
        for formula, size, owl, _, _ in sorted(larger, key=lambda r: r[2] - r[1])[: args.worst]:
            print(f"  {size:5d} / {owl:<5d} {formula}")
    per_formula = [
        {"formula": f, "ours": size, "owl": owl, "ms": round(s * 1e3, 3), "epsilon_jumps": eps}
        for f, size, owl, s, eps in rows
    ]
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"summary": summary, "formulas": per_formula}, indent=1, ensure_ascii=False) + "\n")
    print(f"per-formula comparison: {args.json}")


if __name__ == "__main__":
    main()
