"""The training benchmarks run end to end on the CPU and write their JSON (they must not rot)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import ROOT

from dexhier.benchmarks.sync_audit import call_site
from dexhier.benchmarks.train_throughput import add_stage_args, stage_config


def _run(script: str, *args: str) -> None:
    subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), "--device", "cpu", "--num-worlds", "4",
                    "--minibatch", "16", *args], check=True, cwd=ROOT, capture_output=True, timeout=600)  # fmt: skip


def test_train_throughput_and_update_profile_write_results(tmp_path):
    _run("train_throughput.py", "--iterations", "1", "--env-steps", "2", "--stages", "teacher", "--out", str(tmp_path),
         "--override", "env.scene.multiccd=false")  # fmt: skip
    (result,) = tmp_path.glob("train_throughput-*.json")
    doc = json.loads(result.read_text())
    row = doc["rows"][0]
    assert doc["float32_matmul_precision"] == "highest" and row["tf32"] is False
    assert row["stage"] == "teacher" and row["train_frames_per_s"] > 0 and row["env_frames_per_s"] > 0
    assert row["env_moving_frames_per_s"] > 0 and row["policy_forward_ms"] > 0
    assert row["collect_s"] > 0 and row["update_s"] > 0
    assert row["overrides"] == ["env.scene.multiccd=false"]
    _run("profile_update.py", "--stage", "planner", "--depth", "--out", str(tmp_path))
    (profile,) = tmp_path.glob("profile_update-planner-*.json")
    doc = json.loads(profile.read_text())
    assert doc["minibatch_steps"] >= 1 and doc["ms_per_minibatch_step"] > 0 and doc["by_host_time"]


def test_train_throughput_over_ranks_writes_a_row_per_stage_and_rank_count(tmp_path):
    _run("train_throughput.py", "--iterations", "1", "--stages", "teacher", "--nproc", "1", "2", "--out", str(tmp_path))
    (result,) = tmp_path.glob("train_throughput-*-ranks.json")
    rows = json.loads(result.read_text())["rows"]
    assert [(r["stage"], r["ranks"], r["num_worlds_per_rank"]) for r in rows] == [("teacher", 1, 4), ("teacher", 2, 4)]
    for r in rows:
        assert r["train_frames_per_s"] == pytest.approx(r["ranks"] * r["train_frames_per_s_per_rank"])
        assert r["scaling_efficiency"] > 0 and r["collect_s"] > 0 and r["update_s"] > 0
    assert rows[0]["scaling_efficiency"] == 1.0


def test_the_rank_jobs_get_the_arguments_without_nproc():
    from dexhier.benchmarks.train_throughput import without_option

    argv = ["--device", "cpu", "--nproc", "1", "2", "--stages", "teacher", "--nproc=4"]
    assert without_option(argv, "--nproc") == ["--device", "cpu", "--stages", "teacher"]


def test_sync_audit_writes_a_row_per_phase(tmp_path):
    _run("sync_audit.py", "--stage", "teacher", "--steps", "2", "--out", str(tmp_path))
    (result,) = tmp_path.glob("sync_audit-*-teacher.json")
    rows = json.loads(result.read_text())["rows"]
    assert {(r["phase"], r["site"]) for r in rows} >= {("collect_step", "(all)"), ("update", "(all)")}
    timing = {r["site"]: r["ms"] for r in rows if r["phase"] == "timing"}
    assert set(timing) == {"policy_forward", "collect_step"} and min(timing.values()) > 0


def test_sync_audit_names_call_sites_outside_torch():
    import traceback

    torch_file = str(Path(torch.__file__).parent / "nn" / "modules" / "module.py")
    stack = [traceback.FrameSummary(f, n, name) for f, n, name in [
        (str(ROOT / "dexhier" / "objectives" / "ppo.py"), 10, "update"),
        ("/x/site-packages/torchrl/objectives/ppo.py", 20, "forward"),
        (torch_file, 30, "_call_impl"),
    ]]  # fmt: skip
    assert call_site(stack, 2) == "torchrl/objectives/ppo.py:20 (forward) < dexhier/objectives/ppo.py:10 (update)"


def test_stage_overrides_reach_the_env_and_typos_are_refused():
    import argparse

    from hydra.errors import ConfigCompositionException

    p = argparse.ArgumentParser()
    add_stage_args(p)
    args = p.parse_args(["--device", "cpu", "--preset", "smoke", "--num-worlds", "4", "--override",
                         "env.scene.hand.self_collision=false"])  # fmt: skip
    assert stage_config("teacher", args).env.scene.hand.self_collision is False
    args.override = ["env.scene.hand.selfcollision=false"]
    with pytest.raises(ConfigCompositionException, match="selfcollision"):
        stage_config("teacher", args)
    args.override = ["+env.scene.hand.selfcollision=false"]  # added past hydra: the dataclass refuses it
    with pytest.raises(ValueError, match="self_collision"):
        stage_config("teacher", args)


def test_precision_flags_map_to_the_stage_config_and_the_full_preset_defaults():
    import argparse

    p = argparse.ArgumentParser()
    add_stage_args(p)
    base = ["--device", "cpu", "--num-worlds", "4"]
    full = stage_config("planner", p.parse_args([*base, "--preset", "full"]))
    assert full.float32_matmul_precision == "high" and full.skill.autocast == "bf16"
    assert full.skill.checkpoint is None and full.skill.allow_untrained  # not the student of record
    fp32 = stage_config("planner", p.parse_args([*base, "--preset", "full", "--no-tf32", "--skill-autocast", "none"]))
    assert fp32.float32_matmul_precision == "highest" and fp32.skill.autocast is None
    smoke = stage_config("teacher", p.parse_args([*base, "--preset", "smoke"]))
    assert smoke.float32_matmul_precision == "highest"
    assert stage_config("teacher", p.parse_args([*base, "--preset", "smoke", "--tf32"])).float32_matmul_precision == "high"
    with pytest.raises(ValueError, match="highest"):
        dataclasses.replace(full, float32_matmul_precision="tf32")
