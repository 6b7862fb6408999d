"""benchmarks/time_to_quality.py: the first evaluation reaching the target, the lowest after it, the final."""

from __future__ import annotations

import pytest

from .conftest import import_benchmark


@pytest.fixture(scope="module")
def ttq():
    return import_benchmark("time_to_quality")


def _metrics(seed: int, ratios: list[float], final: float) -> dict:
    evaluations = [{"seconds": 10.0 * (i + 1), "frames": 1000 * (i + 1), "ratio_to_oracle": r}
                   for i, r in enumerate(ratios)]  # fmt: skip
    return {"name": "task", "seed": seed, "evaluations": evaluations, "frames": 1000 * len(ratios),
            "train_seconds": 99.0, "oracle_return": 1.0, "final_last": None, "config": {"eval": {"episodes": 128}},
            "final": {"ratio_to_oracle": final, "episodes": 256, "policy": "best", "policy_frames": 3000}}  # fmt: skip


def test_first_reach_and_lowest_after(ttq):
    run = ttq.summarise(_metrics(0, [0.1, 0.5, 0.92, 0.85, 0.95], 0.93), target=0.9)
    assert (run["frames"], run["seconds"], run["min_after"], run["final_ratio"]) == (3000, 30.0, 0.85, 0.93)
    assert run["final_last_ratio"] == 0.93  # no separate last-weights evaluation: the reported one is the last
    assert run["eval_episodes"] == 128  # the curve's evaluations, as the figure's axis says
    never = ttq.summarise(_metrics(1, [0.1, 0.89], 0.7), target=0.9)
    assert never["frames"] is None and never["min_after"] is None


def test_config_summary_goals(ttq):
    curves = [([0.95, 0.9], 0.91), ([0.5, 0.91, 0.79], 0.95), ([0.2, 0.3, 0.9], 0.92)]
    runs = [ttq.summarise(_metrics(seed, ratios, final), target=0.9) for seed, (ratios, final) in enumerate(curves)]
    summary = ttq.config_summary(runs, target=0.9, floor=0.8)
    assert (summary["reached"], summary["median_frames"], summary["worst_frames"]) == (3, 2000.0, 3000)
    assert summary["lowest_after"] == 0.79 and not summary["kept_floor"]
    assert summary["lowest_final"] == 0.91 and summary["all_final_reach_target"]
    missing = ttq.config_summary([*runs, ttq.summarise(_metrics(3, [0.1], 0.5), target=0.9)], target=0.9, floor=0.8)
    assert missing["worst_frames"] is None and not missing["all_final_reach_target"] and not missing["kept_floor"]
