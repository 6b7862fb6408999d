"""RunLogger: the record of every scalar row, from which a resumed run's log continues without a gap or a duplicate."""

from __future__ import annotations

import copy

import pytest

from torchrl_ltl.errors import ConfigError
from torchrl_ltl.training import RunLogger


def test_csv_resume_drops_rows_after_the_checkpoint(tmp_path):
    logger = RunLogger("csv", exp_name="run", log_dir=tmp_path, config={"lr": 0.1})
    logger.log({"eval/ratio": 0.1}, step=10)
    state = copy.deepcopy(logger.state_dict())  # a checkpoint: saved to disk at this point
    logger.log({"eval/ratio": 0.2}, step=20)  # logged, then the run was killed
    resumed = RunLogger("csv", exp_name="run", log_dir=tmp_path, state=state)
    resumed.log({"eval/ratio": 0.3}, step=20)
    assert (tmp_path / "run" / "scalars" / "eval" / "ratio.csv").read_text() == "10,0.1\n20,0.3\n"
    assert resumed.rows == [[10, {"eval/ratio": 0.1}], [20, {"eval/ratio": 0.3}]]


def test_none_backend_keeps_the_record(tmp_path):
    logger = RunLogger("none", exp_name="run", log_dir=tmp_path / "logs")
    logger.log({"train/loss": 1.5}, step=128)
    assert logger.state_dict() == {"backend": "none", "rows": [[128, {"train/loss": 1.5}]]}
    assert not (tmp_path / "logs").exists()


def test_bad_backend_and_a_changed_one_on_resume(tmp_path):
    with pytest.raises(ConfigError, match="logger.backend='tensorboard'"):
        RunLogger("tensorboard", exp_name="run", log_dir=tmp_path)
    state = RunLogger("csv", exp_name="run", log_dir=tmp_path).state_dict()
    with pytest.raises(ConfigError, match=r"logger\.backend='wandb', but the run being resumed logged to 'csv'"):
        RunLogger("wandb", exp_name="run", log_dir=tmp_path, state=state)
