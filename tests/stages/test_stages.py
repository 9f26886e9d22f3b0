"""Every stage's smoke preset runs end to end, chained through real checkpoints; resume is exact."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import EXPERIMENTS, ROOT, has_gl
from helpers.stages import composed, stage_learner_and_minibatch

from dexhier.stages import run_stage
from dexhier.stages.baseline import BASELINE
from dexhier.stages.distill import DISTILL
from dexhier.stages.estimator import ESTIMATOR
from dexhier.stages.planner import PLANNER
from dexhier.stages.teacher import TEACHER
from dexhier.training import stage_collector

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::FutureWarning", "ignore::DeprecationWarning")


def _cfg(stage: str, out: Path, *overrides: str):
    return composed(stage, f"out_dir={out}", "logger=csv", "progress=false", *overrides)


def _last(out: Path) -> dict:
    return torch.load(out / "latest.pt", weights_only=True)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return tmp_path_factory.mktemp("runs")


@pytest.mark.skipif(importlib.util.find_spec("wandb") is None or importlib.util.find_spec("moviepy") is None,
                    reason="needs wandb and moviepy (the video extra)")
def test_a_training_video_lands_in_the_offline_wandb_run(tmp_path, monkeypatch):
    if not has_gl():
        pytest.skip("no OpenGL backend for MuJoCo's renderer: install libegl1 and libgl1-mesa-dri, or libosmesa6")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.delenv("WANDB_SWEEP_ID", raising=False)
    run_stage(_cfg("train_skill_teacher", tmp_path, "logger=wandb", "video_every=2", "video_steps=3"), TEACHER)
    videos = list(tmp_path.glob("wandb/offline-run-*/files/media/videos/rollout_*"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0, videos


def test_teacher_smoke_logs_rewards_and_checkpoints(runs):
    out = runs / "teacher"
    video = ["video_every=2", "video_steps=3"] if has_gl() else []  # a rendered rollout at iteration 2
    result = run_stage(_cfg("train_skill_teacher", out, *video), TEACHER)
    assert result.iterations == 3 and not result.stopped_early
    row = result.curve[-1]
    for key in ("reward", "info/rotate_reward", "info/sim_faults", "loss_objective", "loss_critic", "frames_per_s"):
        assert key in row, key
    state = _last(out)
    assert state["iteration"] == 3 and state["git"] and state["config"]["stage"] == "train_skill_teacher"
    assert state["extra"]["skill_spec"]["kind"] == "teacher"
    assert (out / "curve.csv").exists() and (out / "csv").is_dir()
    if video:
        videos = list(out.glob("csv/*/videos/rollout_*"))
        assert len(videos) == 1, videos
        assert torch.load(videos[0]).shape[:3] == (1, 3, 3)  # [1, frames, RGB, H, W]


def test_a_fresh_run_refuses_a_used_folder_and_a_misfit_resume_names_the_changed_keys(runs):
    out = runs / "teacher"
    before = (out / "latest.pt").read_bytes(), (out / "config.yaml").read_text()
    with pytest.raises(FileExistsError, match="resume=auto"):
        run_stage(_cfg("train_skill_teacher", out), TEACHER)
    with pytest.raises(ValueError, match=r"model\.teacher\.actor_hidden: \[64, 64\] -> \[32, 32\]"):
        run_stage(_cfg("train_skill_teacher", out, "resume=auto", "model.teacher.actor_hidden=[32,32]"), TEACHER)
    # the networks fit but a hyperparameter changed: half of it would come from the checkpoint
    with pytest.raises(ValueError, match=r"ppo\.lr: 0\.005 -> 0\.001.*start a new run"):
        run_stage(_cfg("train_skill_teacher", out, "resume=auto", "ppo.lr=1e-3"), TEACHER)
    assert ((out / "latest.pt").read_bytes(), (out / "config.yaml").read_text()) == before  # nothing lost
    # a run-control option may change: a longer run (in a copy; later tests read this teacher)
    longer = runs / "teacher-longer"
    shutil.copytree(out, longer)
    state = _last(longer)
    del state["config"]["float32_matmul_precision"]  # as if written before that option existed
    torch.save(state, longer / "latest.pt")
    with pytest.warns(UserWarning, match="predates these options.*float32_matmul_precision"):
        result = run_stage(_cfg("train_skill_teacher", longer, "resume=auto", "total_frames=160", "max_minutes=5"),
                           TEACHER)  # fmt: skip
    assert result.iterations == 5 and _last(longer)["iteration"] == 5


def test_distill_from_teacher_checkpoint_lowers_latent_loss(runs):
    out = runs / "distill"
    cfg = _cfg("distill_skill", out, f"teacher.checkpoint={runs / 'teacher' / 'latest.pt'}", "teacher.allow_untrained=false",
               "total_frames=160", "checkpoint_every=5", "distill.epochs=4")
    result = run_stage(cfg, DISTILL)
    losses = [row["loss_latent"] for row in result.curve]
    assert losses[-1] < losses[0], losses
    assert _last(out)["extra"]["skill_spec"]["kind"] == "student"


def test_planner_on_student_then_estimator_on_planner(runs):
    planner_out = runs / "planner"
    result = run_stage(_cfg("train_planner", planner_out, f"skill.checkpoint={runs / 'distill' / 'latest.pt'}",
                            "skill.allow_untrained=false"), PLANNER)
    row = result.curve[-1]
    assert {"info/distance_reward", "info/success_bonus", "success", "loss_entropy"} <= set(row)
    est_out = runs / "estimator"
    result = run_stage(_cfg("train_estimator", est_out, f"planner_checkpoint={planner_out / 'latest.pt'}",
                            "allow_untrained=false"), ESTIMATOR)
    row = result.curve[-1]
    assert row["loss_pose"] >= 0 and 0 <= row["diverged"] <= 1
    assert set(_last(est_out)["modules"]) == {"estimator", "planner", "skill"}


def test_planner_refuses_a_single_entropy_coefficient(tmp_path):
    with pytest.raises(ValueError, match="ppo.entropy_coeff is set by the stage.*axis_entropy_coeff"):
        PLANNER.config_from(_cfg("train_planner", tmp_path, "+ppo.entropy_coeff=0.01"))


def test_baseline_smoke(runs):
    result = run_stage(_cfg("train_baseline", runs / "baseline"), BASELINE)
    assert result.iterations == 3 and "loss_objective" in result.curve[-1]


def test_full_presets_compose_and_name_every_section():
    for stage in ("train_skill_teacher", "distill_skill", "train_planner", "train_baseline", "train_estimator"):
        cfg = _cfg(stage, Path("/tmp/unused"), "preset=full")
        assert cfg.device == "cuda" and cfg.env.num_worlds == 16384, stage
        # each segment resets every world: without the stagger, every batch would hold the same episode phase
        assert cfg.env.stagger_episodes and cfg.checkpoint_every * cfg.horizon > cfg.env.episode_length, stage
        if "distill" in cfg:  # one gradient step per env step (HORA's stage 2)
            assert cfg.distill.minibatch_size * cfg.distill.epochs == cfg.env.num_worlds, stage
        if "ppo" in cfg:  # measured faster on the GPU; its step is checked free of host reads
            assert cfg.ppo.cuda_graph, stage


def _script(out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(EXPERIMENTS / "train_skill_teacher.py"), f"out_dir={out}", "logger=csv", "progress=false",
           "total_frames=128", "checkpoint_every=2", *extra]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert _script(whole).returncode == 0
    crashed = _script(killed, "crash_after_iteration=3")  # dies mid-segment, after the iteration-2 checkpoint
    assert crashed.returncode == 137, crashed.stderr[-2000:]
    assert _last(killed)["iteration"] == 2
    stale = killed / ".latest.pt.k1ll3d.tmp"  # what a kill during a checkpoint write leaves
    stale.write_bytes(b"partial")
    resumed = _script(killed, "resume=auto")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert not stale.exists()
    a, b = _last(whole), _last(killed)
    assert a["iteration"] == b["iteration"] == 4
    for name in ("skill", "actor", "critic"):
        for key, value in a["modules"][name].items():
            assert torch.equal(value, b["modules"][name][key]), (name, key)
    assert [r["reward"] for r in a["curve"]] == [r["reward"] for r in b["curve"]]
    # the CSV logs hold each step once, as the uninterrupted run's (timings aside)
    logs = lambda run: {p.name: p.read_text() for p in run.glob("csv/*/scalars/*.csv")}  # noqa: E731
    whole_logs, killed_logs = logs(whole), logs(killed)
    assert whole_logs.keys() == killed_logs.keys() and "reward.csv" in whole_logs
    steps = lambda text: [line.split(",")[0] for line in text.splitlines()]  # noqa: E731
    assert all(steps(whole_logs[k]) == steps(killed_logs[k]) for k in whole_logs)
    assert whole_logs["reward.csv"] == killed_logs["reward.csv"]


def test_evaluate_smoke_writes_table_and_sweep(tmp_path):
    cmd = [sys.executable, str(EXPERIMENTS / "evaluate.py"), f"out_dir={tmp_path}", "plots=false", "protocols=[multi]"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    table = (tmp_path / "results.md").read_text()
    for policy in ("hierarchy", "heuristic", "baseline"):
        assert f"| {policy} | multi |" in table
    assert "| hierarchy | multi | estimate |" in table
    assert (tmp_path / "results.csv").exists() and (tmp_path / "sweep_noise.csv").exists()


def test_planner_stage_collects_with_a_bf16_skill():
    """skill.autocast=bf16: the planner stage builds, and its collected batch keeps float32 keys."""
    from dexhier.stages.skills import autocast_dtype

    parts, mb = stage_learner_and_minibatch("planner", "cpu", 4, "skill.autocast=bf16")
    try:
        assert parts.policy.skill_dtype == torch.bfloat16
        floats = {key: v.dtype for key, v in mb.items(True, True) if v.is_floating_point()}
        assert ("skill", "z") in floats and set(floats.values()) == {torch.float32}, floats
    finally:
        parts.env.close()
    with pytest.raises(ValueError, match="skill.autocast='fp8'"):
        autocast_dtype("fp8")


def test_planner_ablation_without_residual_trains():
    """The paper's "no residual" ablation: no Gaussian head, so the bounds penalty is off (with
    a warning) and a whole PPO update runs on the categorical axis head alone."""
    with pytest.warns(UserWarning, match="bounds_coeff"):
        parts, _ = stage_learner_and_minibatch("planner", "cpu", 4, "model.planner.use_residual=false")
    try:
        assert parts.learner.loss.bounds_coeff == 0.0
        collector = stage_collector(parts, frames_per_batch=4 * 8, total_frames=4 * 8)
        batch = next(iter(collector))
        collector.shutdown(close_env=False)
        out = parts.learner.update(batch)
        assert torch.isfinite(out["loss_objective"]) and ("plan", "residual") not in batch.keys(True)
    finally:
        parts.env.close()


def test_planner_gae_reads_the_next_steps_z(tmp_path):
    """The critic reads z_t at the root and, on "next", the z of the next observation: the
    rollout's z_{t+1} where the episode goes on, which is what the skill gives on that next
    observation; the skill's own pass after the batch's last step; z_t where an episode ended."""
    cfg = PLANNER.config_from(_cfg("train_planner", tmp_path, "env.num_worlds=4", "env.episode_length=5"))
    parts = PLANNER.build(cfg, torch.device("cpu"))
    try:
        assert parts.learner.critic_reads_z and parts.policy.skill.latent_in_keys[-1] == ("history", "depth_embedding")
        collector = stage_collector(parts, frames_per_batch=4 * cfg.horizon, total_frames=4 * cfg.horizon)
        batch = next(iter(collector))
        collector.shutdown(close_env=False)
        assert ("next", "skill", "z") not in batch.keys(True)
        parts.learner.compute_advantage(batch)
        nxt_z, z = batch.get(("next", "skill", "z")), batch.get(("skill", "z"))
        ended = batch.get(("next", "done")).squeeze(-1)[:, :-1]
        assert ended.any() and (~ended).any()
        torch.testing.assert_close(nxt_z[:, :-1][~ended], z[:, 1:][~ended])
        torch.testing.assert_close(nxt_z[:, :-1][ended], z[:, :-1][ended])
        nxt = batch.get("next")
        for t in range(nxt.shape[1]):  # the rows that go on are what the skill gives on "next"
            own = parts.policy.skill_latent(nxt[:, t]).get(("skill", "z"))
            rows = ~ended[:, t] if t < nxt.shape[1] - 1 else slice(None)
            torch.testing.assert_close(nxt_z[:, t][rows], own[rows])
    finally:
        parts.env.close()


def test_quiet_warp_silences_the_kernel_load_log():
    import warp as wp

    from dexhier.stages.runner import quiet_warp

    before = wp.config.log_level
    try:
        quiet_warp()
        assert wp.config.log_level > wp.LOG_INFO  # the "Module ... load" lines are INFO
    finally:
        wp.config.log_level = before


def test_the_planner_follows_the_skills_latent_width(tmp_path):
    cfg = PLANNER.config_from(_cfg("train_planner", tmp_path, "+skill.options.latent_dim=4"))
    parts = PLANNER.build(cfg, torch.device("cpu"))
    try:
        assert parts.policy.config.latent_dim == 4 and parts.policy.skill.config.latent_dim == 4
    finally:
        parts.env.close()
    with pytest.raises(ValueError, match="model.planner.latent_dim is set by the stage .follows the skill's z"):
        PLANNER.config_from(_cfg("train_planner", tmp_path, "+skill.options.latent_dim=4",
                                 "+model.planner.latent_dim=6"))  # fmt: skip
