"""Shared synthetic TensorDicts for the module tests (no env needed)."""

from __future__ import annotations

import torch
from tensordict import TensorDict

from dexhier.rotations import quat_normalize


def synthetic_obs(batch: int, *, seed: int = 0, steps: int = 30, depth_hw: int = 40) -> TensorDict:
    """Every observation key the modules read, with random values and long histories."""
    g = torch.Generator().manual_seed(seed)

    def randn(*shape):
        return torch.randn(*shape, generator=g)

    return TensorDict(
        {
            "joint_pos": randn(batch, 16),
            "joint_target": randn(batch, 16),
            "object_pos_obs": randn(batch, 3) * 0.01,
            "object_quat_obs": quat_normalize(randn(batch, 4)),
            "goal_quat": quat_normalize(randn(batch, 4)),
            "priv_info": randn(batch, 9),
            "depth": randn(batch, 1, depth_hw, depth_hw).abs(),
            "rot_axis": torch.eye(3)[torch.randint(0, 3, (batch,), generator=g)],
            ("history", "joint_pos"): randn(batch, steps, 16),
            ("history", "joint_target"): randn(batch, steps, 16),
            ("history", "object_pos_obs"): randn(batch, 6, 3) * 0.01,
            ("history", "object_quat_obs"): quat_normalize(randn(batch, 6, 4)),
        },
        batch_size=[batch],
    )
