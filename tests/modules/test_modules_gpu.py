"""CUDA-only checks of the modules (skipped without CUDA)."""

from __future__ import annotations

import pytest
import torch

pytestmark = pytest.mark.gpu


def test_planner_actor_samples_without_a_sync():
    """The planner's axis head (SyncFreeCategorical) samples under sync-debug "error";
    torch.distributions.Categorical's multinomial checks its probabilities on the host."""
    from tensordict import TensorDict

    from dexhier.modules import PlannerConfig, make_planner_actor

    actor = make_planner_actor(PlannerConfig(inputs="quat_diff", use_skill_feedback=False)).cuda()
    n = 4096
    quat = torch.nn.functional.normalize(torch.randn(n, 1, 4, device="cuda"), dim=-1)
    td = TensorDict({("history", "planner_state", "object_quat"): quat,
                     "goal_quat": torch.nn.functional.normalize(torch.randn(n, 4, device="cuda"), dim=-1)},
                    [n], device="cuda")  # fmt: skip
    actor(td.clone())  # warm-up (lazy inits, cuBLAS handles)
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        out = actor(td.clone())
    finally:
        torch.cuda.set_sync_debug_mode("default")
    assert out["plan", "axis"].shape == (n,) and out["plan", "axis"].dtype == torch.int64
