"""examples/compose.py runs end to end: world, Spot's LDGBA, product env, DQN, scores against the oracle."""

from __future__ import annotations

import runpy
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "compose.py"


def test_compose_scores_against_the_oracle():
    scores = runpy.run_path(str(EXAMPLE))["main"](frames=2048)
    assert set(scores) == {"DQN", "untrained", "oracle"}
    assert scores["oracle"] == pytest.approx(1.0, abs=0.1)  # 64 Monte Carlo episodes of the exact optimum
    assert 0.0 <= scores["DQN"] < 1.2 and 0.0 <= scores["untrained"] < 0.5


def test_compose_runs_as_a_script():
    out = subprocess.run([sys.executable, str(EXAMPLE), "--frames", "1024"], capture_output=True, text=True, check=True)
    assert "2 acceptance sets" in out.stdout and out.stdout.count("ratio to oracle") == 3
