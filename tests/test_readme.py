"""The README stays true: its quoted code is examples/compose.py's, CI runs its commands, its configs exist."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.S)


def test_the_pieces_quote_examples_compose():
    example = (ROOT / "examples" / "compose.py").read_text()
    (quote,) = [block for block in _blocks("python") if "make_product_env" in block]
    for line in quote.strip().splitlines():
        assert line.strip() in example, line


def test_ci_installs_and_tests_as_the_readme_says():
    setup, main, tests = _blocks("bash")[:3]
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install -e ".[dev]"' in setup and 'python -m pip install -q -e ".[dev]"' in ci
    assert tests.strip() == "python -m pytest" and ci.strip().endswith("python -m pytest")
    assert main.strip() == "python recipes/dqn.py --config-name quickstart"


def test_every_config_and_file_named_exists():
    for name in re.findall(r"--config-name (\w+)", README):
        assert (ROOT / "recipes" / "config" / f"{name}.yaml").is_file(), name
    for path in re.findall(r"\]\(((?:results|examples)/[^)]+)\)", README):
        assert (ROOT / path).is_file(), path


def test_the_bring_your_own_env_block_runs():
    (block,) = [block for block in _blocks("python") if "HoldWrapper" in block]
    exec(compile(block, "README.md", "exec"), {})
