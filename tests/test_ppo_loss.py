"""The stages' PPO loss: TorchRL's values, without host reads (the planner's composite action
with per-head entropy weights is where TorchRL's own loss reads back four times per minibatch)."""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.objectives import ClipPPOLoss

from dexhier.objectives.ppo import make_ppo_loss
from dexhier.training import stage_collector

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments"))

from stages.baseline import build_baseline_stage  # noqa: E402
from stages.planner import build_planner_stage  # noqa: E402
from stages.teacher import build_teacher_stage  # noqa: E402
from test_objectives_ppo import step_on_meta  # noqa: E402

WORLDS = 4
# PPO stage -> (its config folder, its builder)
PPO_STAGES = {
    "teacher": ("train_skill_teacher", build_teacher_stage),
    "planner": ("train_planner", build_planner_stage),
    "baseline": ("train_baseline", build_baseline_stage),
}


def stage_learner_and_minibatch(stage: str, device: str = "cpu", worlds: int = WORLDS, *overrides: str):
    """``(parts, minibatch)``: the smoke preset of a PPO stage and one minibatch of its own batch."""
    folder, build = PPO_STAGES[stage]
    with initialize_config_dir(config_dir=str(ROOT / "experiments" / "configs" / folder), version_base="1.3"):
        cfg = compose("config", overrides=["preset=smoke", f"env.num_worlds={worlds}", "logger=none", *overrides])
    torch.manual_seed(0)
    parts = build(cfg, torch.device(device))
    frames = worlds * int(cfg.horizon)
    collector = stage_collector(parts, frames_per_batch=frames, total_frames=frames)
    batch = next(iter(collector))
    collector.shutdown(close_env=False)
    parts.learner.compute_advantage(batch)
    parts.learner.buffer.extend(batch.select(*parts.learner.buffer_keys).reshape(-1))
    return parts, parts.learner.buffer.sample()


@pytest.fixture(scope="module")
def planner_minibatch():
    parts, mb = stage_learner_and_minibatch("planner")
    yield parts.learner, mb
    parts.env.close()


def test_planner_loss_matches_torchrl_clip_ppo_loss(planner_minibatch):
    learner, mb = planner_minibatch
    assert learner.loss._entropy_coeff_map, "the planner weighs its entropy per head"
    ours = learner.loss
    theirs = make_ppo_loss(ours.actor_network, ours.critic_network, learner.config,
                           normalized_value=learner.value_norm is not None, loss_class=ClipPPOLoss)  # fmt: skip
    torch.manual_seed(1)
    out_ours = ours(mb.clone())
    torch.manual_seed(1)
    out_theirs = theirs(mb.clone())
    for key in ("loss_objective", "loss_critic", "loss_entropy", "entropy", "kl_approx", "clip_fraction"):
        torch.testing.assert_close(out_ours[key], out_theirs[key], msg=key)
    torch.testing.assert_close(out_ours["composite_entropy"], out_theirs["composite_entropy"])


def test_planner_minibatch_step_reads_nothing_back(planner_minibatch):
    learner, mb = planner_minibatch
    row = step_on_meta(copy.deepcopy(learner), mb.clone())
    assert {"loss_objective", "loss_critic", "loss_entropy", "grad_norm"} <= set(row)


@pytest.mark.parametrize("stage", ["teacher", "baseline"])
def test_other_stages_minibatch_step_reads_nothing_back(stage):
    """Every ``full`` preset turns ``ppo.cuda_graph`` on, which needs a step free of host reads."""
    parts, mb = stage_learner_and_minibatch(stage)
    try:
        row = step_on_meta(parts.learner, mb.clone())
    finally:
        parts.env.close()
    assert {"loss_objective", "loss_critic", "grad_norm"} <= set(row)
