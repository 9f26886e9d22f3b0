"""CUDA-only checks of the PPO stages: their minibatch steps run without a host sync and capture (skipped without CUDA)."""

from __future__ import annotations

import pytest
import torch
from helpers.ppo import step_without_sync
from helpers.stages import stage_learner_and_minibatch

pytestmark = pytest.mark.gpu


@pytest.mark.parametrize("stage", ["teacher", "planner", "baseline"])
def test_stage_minibatch_step_never_waits_and_captures(stage):
    """Each PPO stage's step (the planner's with its composite action and per-head entropy
    weights) runs without a host sync, and ``ppo.cuda_graph`` (on in every ``full`` preset)
    captures it (a capture fails on any sync or host copy) and replays it."""
    parts, mb = stage_learner_and_minibatch(stage, "cuda", 64, "ppo.cuda_graph=true")
    learner = parts.learner
    step_without_sync(learner, mb)
    step = learner._graph_step()  # CudaGraphModule synchronises by itself: no debug mode here
    rows = [step(mb.clone()) for _ in range(4)]  # warm-up, capture, two replays
    assert all(torch.isfinite(v).all() for row in rows for v in row.values())
    parts.env.close()
