"""benchmarks/results_table.py renders the kept results and names each run's non-default frame budget."""

from __future__ import annotations

import copy
import importlib
import json
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
RESULTS = BENCHMARKS.parent / "results" / "dqn"


@pytest.fixture(scope="module")
def results_table():
    sys.path.insert(0, str(BENCHMARKS))  # the script's folder, as when it is run
    try:
        yield importlib.import_module("results_table")
    finally:
        sys.path.remove(str(BENCHMARKS))


def test_every_kept_run_gets_a_row(results_table):
    runs = results_table.load(RESULTS)
    assert "task2_static_q" in runs and len(runs["task2_static_q"]) >= 3
    rows = results_table.table(runs).splitlines()[2:]
    assert len(rows) == len(runs)
    assert all(row.count("|") == 11 for row in rows)


def test_command_shows_a_frame_override(results_table):
    metrics = json.loads((RESULTS / "task2_static_q" / "seed0" / "metrics.json").read_text())
    assert "total_frames" not in results_table.command("task2_static_q", metrics)
    shorter = copy.deepcopy(metrics)
    shorter["config"]["collector"]["total_frames"] = 1_500_000
    assert results_table.command("task2_static_q", shorter).endswith("collector.total_frames=1_500_000`")
