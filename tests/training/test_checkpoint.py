"""Checkpoints: atomic files with ordinary permissions, folders accepted, clear errors."""

from __future__ import annotations

import os
import stat

import pytest
import torch

from dexhier.training.checkpoint import (
    config_differences,
    load_checkpoint,
    resolve_resume,
    save_checkpoint,
)


def _state(stage: str = "train_planner", **extra) -> dict:
    return {"iteration": 4, "config": {"stage": stage, "ppo": {"lr": 1e-3}}, "git": "abc",
            "modules": {"planner": {"w": torch.ones(2)}}, "extra": extra}  # fmt: skip


def test_a_folder_loads_its_latest_checkpoint_and_files_are_readable_like_any_other(tmp_path):
    path = save_checkpoint(_state(planner_spec={}), tmp_path, iteration=4, keep_every=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ckpt_000004.pt", "latest.pt"]  # no temporary left
    state = load_checkpoint(tmp_path, extra=["planner_spec"], modules=["planner"], producer="train_planner")
    assert torch.equal(state["modules"]["planner"]["w"], torch.ones(2))
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_the_wrong_kind_of_checkpoint_names_what_it_is_and_what_to_pass(tmp_path):
    save_checkpoint(_state("train_skill_teacher"), tmp_path, iteration=4, keep_every=False)
    with pytest.raises(ValueError, match=r"train_skill_teacher checkpoint and holds no extra\['estimator_spec'\], "
                                         r"modules\['estimator'\]; pass a train_estimator checkpoint"):
        load_checkpoint(tmp_path / "latest.pt", extra=["estimator_spec"], modules=["estimator"],
                        producer="train_estimator")  # fmt: skip
    with pytest.raises(FileNotFoundError, match="pass a train_planner checkpoint"):
        load_checkpoint(tmp_path / "nope.pt", producer="train_planner")
    torch.save({"weights": 1}, tmp_path / "foreign.pt")
    with pytest.raises(KeyError, match="not a DexHier checkpoint"):
        load_checkpoint(tmp_path / "foreign.pt")


def test_resume_options_and_a_fresh_run_into_a_used_folder(tmp_path):
    assert resolve_resume(None, tmp_path) is None and resolve_resume("auto", tmp_path) is None
    with pytest.raises(FileNotFoundError, match="run without resume"):
        resolve_resume("latest", tmp_path)
    save_checkpoint(_state(), tmp_path, iteration=4, keep_every=False)
    assert resolve_resume("auto", tmp_path) == tmp_path / "latest.pt" == resolve_resume(str(tmp_path), "/x")
    with pytest.raises(FileExistsError, match="resume=auto to continue it"):
        resolve_resume(None, tmp_path)


def test_config_differences_lists_changed_added_and_removed_leaves():
    old = {"model": {"hidden": [64, 64], "act": "elu"}, "seed": 0}
    new = {"model": {"hidden": [32, 32]}, "seed": 0, "lr": 1e-3}
    assert config_differences(old, new) == [
        "lr: '<absent>' -> 0.001", "model.act: 'elu' -> '<absent>'", "model.hidden: [64, 64] -> [32, 32]",
    ]  # fmt: skip
    # options newer than the old config left out (a resume warns about those, refuses the rest)
    assert config_differences(old, new, added=False) == ["model.act: 'elu' -> '<absent>'",
                                                         "model.hidden: [64, 64] -> [32, 32]"]  # fmt: skip


class _Payload:
    """Stands for any pickled object: unpickling one could run code."""

    def __reduce__(self):
        return (os.getcwd, ())


def test_a_checkpoint_that_would_run_code_is_refused(tmp_path):
    torch.save({**_state(), "payload": _Payload()}, tmp_path / "latest.pt")
    with pytest.raises(ValueError, match="could run code"):
        load_checkpoint(tmp_path)
