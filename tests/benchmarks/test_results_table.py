"""benchmarks/results_table.py renders the kept results, each with the command that reproduces the run."""

from __future__ import annotations

import copy
import json

import pytest

from .conftest import BENCHMARKS, import_benchmark

RESULTS = BENCHMARKS.parent / "results" / "dqn"


@pytest.fixture(scope="module")
def results_table():
    return import_benchmark("results_table")


def test_every_kept_run_gets_a_row(results_table):
    runs = results_table.load(RESULTS)
    assert "task2_static_q" in runs and len(runs["task2_static_q"]) >= 3
    rows = results_table.table(runs).splitlines()[2:]
    assert len(rows) == len(runs)
    assert all(row.count("|") == 11 for row in rows)


def test_command_gives_what_the_file_does_not(results_table):
    metrics = json.loads((RESULTS / "task2_static_q" / "seed0" / "metrics.json").read_text())
    assert results_table.command(metrics) == "`python recipes/dqn.py --config-name task2_static_q seed=<k>`"
    shorter = copy.deepcopy(metrics)
    shorter["config"]["collector"]["total_frames"] = 1_500_000  # ε still annealed over the file's 100,000 frames
    assert results_table.command(shorter).endswith("collector.total_frames=1_500_000`")
    shorter["config"]["exploration"]["annealing_frames"] = None  # over 20 % of the run: counted by its effect
    assert results_table.command(shorter).endswith(
        "collector.total_frames=1_500_000 exploration.annealing_frames=300_000`"
    )
    shorter["config"]["optim"]["lr"] = 0.01
    shorter["config"]["logger"]["backend"] = "none"  # how a run logs does not change what it learns
    assert "optim.lr=0.01" in results_table.command(shorter) and "logger" not in results_table.command(shorter)
