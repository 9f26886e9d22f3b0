"""The stages' PPO loss: TorchRL's values, without host reads (the planner's composite action
with per-head entropy weights is where TorchRL's own loss reads back four times per minibatch)."""

from __future__ import annotations

import copy

import pytest
import torch
from helpers.ppo import step_on_meta
from helpers.stages import stage_learner_and_minibatch
from torchrl.objectives import ClipPPOLoss

from dexhier.objectives.ppo import make_ppo_loss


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
