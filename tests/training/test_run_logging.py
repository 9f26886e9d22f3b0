"""Loggers: W&B offline unless configured, online under a sweep agent, CSV where wandb is missing."""

from __future__ import annotations

import importlib.util

import pytest

from dexhier.training import run_logging
from dexhier.training.run_logging import default_wandb_mode, make_logger


def test_wandb_is_offline_by_default_and_the_users_mode_wins(monkeypatch):
    monkeypatch.delenv("WANDB_MODE", raising=False)
    monkeypatch.delenv("WANDB_SWEEP_ID", raising=False)
    assert default_wandb_mode() == "offline"
    monkeypatch.setenv("WANDB_MODE", "online")
    assert default_wandb_mode() == "online"


def test_a_sweep_agents_run_goes_online_and_an_offline_one_is_warned_about(monkeypatch):
    monkeypatch.setenv("WANDB_SWEEP_ID", "abc123")
    monkeypatch.delenv("WANDB_MODE", raising=False)
    assert default_wandb_mode() == "online"
    monkeypatch.setenv("WANDB_MODE", "offline")
    with pytest.warns(UserWarning, match="sweep never sees"):
        assert default_wandb_mode() == "offline"


def test_auto_falls_back_to_csv_with_a_warning_when_wandb_is_missing(monkeypatch, tmp_path):
    real = importlib.util.find_spec
    monkeypatch.setattr(run_logging.importlib.util, "find_spec", lambda name: None if name == "wandb" else real(name))
    with pytest.warns(UserWarning, match="logging to CSV"):
        logger = make_logger("auto", out_dir=tmp_path, exp_name="run", config={"lr": 1e-3})
    logger.log_scalar("reward", 1.5, step=0)
    assert type(logger).__name__ == "CSVLogger" and (tmp_path / "csv").is_dir()
    with pytest.raises(ImportError, match="logger=csv"):
        make_logger("wandb", out_dir=tmp_path, exp_name="run")
    with pytest.raises(ValueError, match="choose one of"):
        make_logger("tensorboard", out_dir=tmp_path, exp_name="run")


@pytest.mark.skipif(importlib.util.find_spec("wandb") is None, reason="needs wandb")
def test_a_resumed_run_logs_into_the_same_wandb_run(monkeypatch, tmp_path):
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.delenv("WANDB_SWEEP_ID", raising=False)
    ids = []
    for _ in range(2):  # the first run, then its resumption in the same folder
        logger = make_logger("wandb", out_dir=tmp_path, exp_name="run")
        ids.append(logger.experiment.id)
        logger.experiment.finish()
    assert ids[0] == ids[1] == (tmp_path / run_logging.RUN_ID_FILE).read_text().strip()
