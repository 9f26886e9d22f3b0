"""Training in legs: a leg resumes the record, trains, and writes the record files; names resolve."""

from __future__ import annotations

import json

import pytest
from helpers.stages import typed

from dexhier.training import legs
from dexhier.training.checkpoint import checkpoint_file, load_checkpoint, save_checkpoint
from dexhier.training.legs import LEG_STAGES, plateaued
from dexhier.training.legs import main as leg_main


@pytest.fixture
def records(tmp_path, monkeypatch):
    root = tmp_path / "records"
    monkeypatch.setenv("DEXHIER_CHECKPOINTS", str(root))
    return root


def test_two_legs_continue_one_run_and_leave_the_record_files(records, tmp_path):
    leg_main(["skill_teacher", "--minutes", "1", "--preset", "smoke", "--work", str(tmp_path / "lease1")])
    record = records / "skill_teacher"
    assert {"latest.pt", "curve.csv", "curve.png", "config.yaml", "summary.json"} <= {p.name for p in record.iterdir()}
    # a second session starts from the record (its work folder is new) and trains on
    leg_main(["skill_teacher", "--minutes", "1", "--preset", "smoke", "--work", str(tmp_path / "lease2"),
              "--export", str(tmp_path / "out"), "--", "total_frames=192"])
    summary = json.loads((record / "summary.json").read_text())
    assert [(leg["frames_start"], leg["frames_end"]) for leg in summary["legs"]] == [(0, 96), (96, 192)]
    assert summary["frames"] == 192 and summary["card"] == "cpu"
    assert "episode_length" in summary["last (mean of 10 logged rows)"]
    assert summary["stop_early"]["plateaued"] is None  # far shorter than the 2e8-frame window
    assert load_checkpoint("teacher")["frames"] == 192  # the record loads by name
    assert json.loads((tmp_path / "out" / "summary.json").read_text()) == summary


def test_a_leg_under_a_hard_limit_stops_in_time_to_write_its_record(records, tmp_path, monkeypatch, capfd):
    """``--limit-minutes`` counts start-up: a limit that start-up alone outlasts still ends the leg
    after one iteration, checkpointed and recorded, where a kill at the limit would lose it."""
    with pytest.raises(ValueError, match="limit_minutes=1.0 leaves no time to train"):
        leg_main(["skill_teacher", "--minutes", "1", "--limit-minutes", "1", "--work", str(tmp_path / "no")])
    monkeypatch.setattr(legs, "FINISH_S", 0.0)
    leg_main(["skill_teacher", "--minutes", "5", "--limit-minutes", "0.01", "--preset", "smoke",
              "--work", str(tmp_path / "leg"), "--", "total_frames=100000"])
    assert "wall-clock budget (5.0 min or stop_by" in capfd.readouterr().out
    summary = json.loads((records / "skill_teacher" / "summary.json").read_text())
    assert summary["iterations"] == 1 and summary["legs"][0]["frames_end"] == summary["frames"] > 0


def test_a_record_name_resolves_to_its_folder_and_a_missing_one_says_where_it_looked(records):
    with pytest.raises(FileNotFoundError, match="checkpoint of record 'student'"):
        checkpoint_file("student")
    save_checkpoint({"iteration": 1, "config": {}, "git": "x"}, records / "skill_student", iteration=1,
                    keep_every=False)
    assert checkpoint_file("student") == records / "skill_student" / "latest.pt"
    with pytest.raises(FileNotFoundError):
        load_checkpoint("not_a_record")


def test_plateau_compares_the_last_window_with_the_best_before_it():
    def curve(values):
        return [{"frames": 10 * i, "a": v} for i, v in enumerate(values)]

    rising = curve([float(i) for i in range(40)])
    assert plateaued(rising, ("a",), 100)["plateaued"] is False
    flat = curve([1.0] * 20 + [0.5] * 20)
    assert plateaued(flat, ("a",), 100)["plateaued"] is True
    assert plateaued(curve([1.0] * 5), ("a",), 100)["plateaued"] is None


def test_a_falling_loss_is_an_improvement_for_lower_is_better_keys():
    falling = [{"frames": 10 * i, "loss": 1.0 / (i + 1)} for i in range(40)]
    assert plateaued(falling, ("loss",), 100, lower_is_better=("loss",))["plateaued"] is False
    assert plateaued(falling, ("loss",), 100)["plateaued"] is True  # read as a score, it only fell


@pytest.mark.parametrize("stages", [("skill_student",), ("planner",), ("estimator",), ("baseline", "baseline_estimator")],
                         ids=lambda s: "+".join(s))
def test_every_stage_of_the_campaign_trains_a_leg_and_logs_its_figures(stages, records, tmp_path):
    """Each stage's smoke leg runs, and its curve logs every key figure and stop-early figure (the
    baseline's estimator reads the baseline of record, so that pair runs in order)."""
    for stage in stages:
        leg_main([stage, "--minutes", "1", "--preset", "smoke", "--work", str(tmp_path / stage)])
        spec = LEG_STAGES[stage]
        summary = json.loads((records / stage / "summary.json").read_text())
        logged = summary["last (mean of 10 logged rows)"]
        assert set(spec.key_figures) <= set(logged), f"{stage}: {set(spec.key_figures) - set(logged)} never logged"
        assert set(spec.plateau_keys) <= set(logged) and set(spec.lower_is_better) <= set(spec.plateau_keys)
        assert summary["frames"] > 0 and summary["stop_early"]["plateaued"] is None


@pytest.mark.parametrize("stage", sorted(LEG_STAGES))
def test_every_stage_of_the_campaign_accepts_its_full_preset_with_the_leg_overrides(stage):
    """The GPU legs run the full presets, which the smoke legs above do not compose: each must
    make a valid typed config with the leg's own overrides (a bad pairing fails here, not on a lease)."""
    spec = LEG_STAGES[stage]
    cfg = typed(spec.script.removesuffix(".py"), "preset=full", *spec.overrides)
    assert cfg.total_frames >= 500_000_000  # the campaign's budget, not a smoke run's
