"""CUDA-only checks of the PPO learner: no host sync in its step, and its CUDA graph (skipped without CUDA)."""

from __future__ import annotations

import pytest
import torch
from helpers.ppo import collected_batch, learner_and_minibatch, step_without_sync

pytestmark = pytest.mark.gpu


def test_ppo_minibatch_step_never_waits_for_the_gpu():
    """Loss, backward, clipping, fused Adam and the KL-adaptive rate run without a host sync."""
    row = step_without_sync(*learner_and_minibatch("cuda"))
    assert all(torch.isfinite(v).all() for v in row.values())


def test_graphed_minibatch_step_matches_the_eager_one():
    """The captured PPO step (``cuda_graph``) reads each new minibatch and updates the same
    parameters and learning rate as the eager step, through warm-up, capture and replays."""
    torch.manual_seed(0)
    eager, mb = learner_and_minibatch("cuda")
    torch.manual_seed(0)
    graphed, _ = learner_and_minibatch("cuda", cuda_graph=True)
    step = graphed._graph_step()
    for i in range(6):  # one eager warm-up, the capture (which also steps), four replays
        mb_i = mb.clone()
        mb_i["obs"] += 0.1 * i  # a new minibatch each time: the graph must read it
        row_e, row_g = eager.minibatch_step(mb_i.clone()), step(mb_i.clone())
        for k in ("loss_objective", "loss_critic", "grad_norm", "kl_approx"):
            torch.testing.assert_close(row_g[k], row_e[k], rtol=1e-4, atol=1e-6)
    for p_e, p_g in zip(eager.params, graphed.params, strict=True):
        torch.testing.assert_close(p_g, p_e, rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(graphed.schedule.lr, eager.schedule.lr)


@pytest.mark.parametrize("kl_reference", ["collect", "previous_epoch"])
def test_graphed_update_matches_the_eager_one(kl_reference):
    """A whole update (GAE, epochs of minibatches, the adaptive rate) with the captured step
    matches the eager one, with either KL reference (``previous_epoch`` adds reference keys to
    every minibatch and writes the step's Gaussian back between replays)."""
    learners = []
    for graph in (False, True):
        torch.manual_seed(0)
        learners.append(learner_and_minibatch("cuda", 64, minibatch_size=16, epochs=3, cuda_graph=graph,
                                              kl_reference=kl_reference))
    metrics = []
    for learner, mb in learners:
        torch.manual_seed(1)  # the same minibatch order
        batch = collected_batch(mb, reward=torch.linspace(-1, 1, 64, device="cuda").reshape(8, 8, 1),
                                next_obs=mb.get("obs").reshape(8, 8, 8).flip(0))
        metrics.append(learner.update(batch))
    (eager, _), (graphed, _) = learners
    for k in ("kl", "kl_collect", "loss_objective"):
        torch.testing.assert_close(metrics[1][k], metrics[0][k], rtol=1e-3, atol=1e-6)
    for p_e, p_g in zip(eager.params, graphed.params, strict=True):
        torch.testing.assert_close(p_g, p_e, rtol=1e-3, atol=1e-5)
