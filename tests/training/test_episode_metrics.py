"""``batch_metrics``: per-step means, fault counts and means over the episodes that finished."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict

from dexhier.training import batch_metrics


def _batch(done, reached, success, faults):
    n, t = done.shape
    nxt = TensorDict({"reward": torch.arange(n * t, dtype=torch.float32).reshape(n, t, 1),
                      "done": done[..., None], "success": success[..., None],
                      "goal_reached": reached[..., None],
                      "step_count": torch.full((n, t, 1), 7), "episode_reward": torch.full((n, t, 1), 2.0),
                      "info": {"sim_faults": faults[..., None]}}, [n, t])
    return TensorDict({"next": nxt}, [n, t])


def test_episode_success_counts_finished_episodes_only():
    done = torch.tensor([[False, True, False], [False, False, True], [False, False, False]])
    # world 0 reached the goal and finished; world 1 finished without it; world 2 reached it but
    # its episode runs on, so it must not count
    reached = torch.tensor([[True, True, False], [False, False, False], [True, True, True]])
    success = torch.tensor([[True, False, False], [False, False, False], [True, True, True]])
    out = batch_metrics(_batch(done, reached, success, torch.tensor([[0, 1, 0], [0, 0, 0], [2, 0, 0]])))
    assert out["episodes"].item() == 2
    assert out["episode_success"].item() == 0.5
    assert math.isclose(out["success"].item(), 4 / 9, rel_tol=1e-6)
    assert out["info/sim_faults"].item() == 3  # a count, not a mean
    assert out["episode_length"].item() == 7 and out["episode_reward"].item() == 2.0


def test_episode_means_are_nan_without_a_finished_episode():
    done = torch.zeros(2, 2, dtype=torch.bool)
    flags = torch.ones(2, 2, dtype=torch.bool)
    out = batch_metrics(_batch(done, flags, flags, torch.zeros(2, 2, dtype=torch.long)))
    assert out["episodes"].item() == 0
    assert all(math.isnan(out[k].item()) for k in ("episode_success", "episode_length", "episode_reward"))
