"""ε schedules: pure functions of the progress; the recipes' schedules are fractions of the run unless in frames."""

from __future__ import annotations

import math
import warnings

import pytest

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.modules import make_egreedy_module, make_q_actor
from torchrl_ltl.training import EpsilonSchedule, ExplorationConfig, make_schedule


def test_schedules_and_egreedy():
    linear = EpsilonSchedule("linear", eps_init=1.0, eps_end=0.0, annealing_frames=100)
    assert [linear(f, 0) for f in (0, 50, 100, 1000)] == [1.0, 0.5, 0.0, 0.0]
    paper = EpsilonSchedule("exponential", eps_init=1.0, eps_end=0.001, total_episodes=100)
    assert paper(0, 0) == 1.0 and paper(0, 50) == pytest.approx(math.exp(-6)) and paper(10**9, 100) == 0.001
    assert paper(123, 50) == paper(0, 50)  # per episode, not per frame
    egreedy = make_egreedy_module(make_q_actor("mlp", feature_dim=2, window_length=3, num_actions=4))
    assert paper.apply(egreedy, 0, 50) == pytest.approx(float(egreedy.eps))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "cosine"}, "kind='cosine'"),
        ({"eps_init": 0.1, "eps_end": 0.2}, "eps_end <= eps_init"),
        ({"kind": "exponential"}, "needs total_episodes"),
        ({"kind": "exponential", "total_episodes": 10, "decay_rate": 0.0}, "decay_rate must be > 0"),
        ({"annealing_frames": 0}, "annealing_frames must be >= 1"),
    ],
)
def test_schedule_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        EpsilonSchedule(**kwargs)


def test_annealing_is_a_fraction_of_the_run_unless_in_frames():
    # A shortened run still anneals: the same config over 300,000 or 3,000,000 frames reaches eps_end at 20 %.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for total in (300_000, 3_000_000):
            schedule = make_schedule(ExplorationConfig(), total_frames=total, max_steps=600)
            assert schedule.annealing_frames == total // 5 and schedule(total // 5, 0) == pytest.approx(0.05)
        fixed = make_schedule(ExplorationConfig(annealing_frames=50_000), total_frames=300_000, max_steps=600)
    assert fixed.annealing_frames == 50_000
    too_long = ExplorationConfig(annealing_frames=600_000)
    with pytest.warns(UserWarning, match=r"annealing_frames=600,000 exceeds collector\.total_frames=300,000"):
        make_schedule(too_long, total_frames=300_000, max_steps=600)
    paper = make_schedule(ExplorationConfig(schedule="exponential"), total_frames=9_000_000, max_steps=600)
    assert paper.total_episodes == 15_000  # the paper's Task 2 episodes
