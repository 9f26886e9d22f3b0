"""The planner's discrete action: which canonical rotation axis the skill runs, or STOP.

Index order (exported as :data:`PLAN_AXIS_NAMES`): ``0 +x, 1 -x, 2 +y, 3 -y, 4 +z, 5 -z,
6 STOP``. Axes are in the hand (palm) frame, like the rotation env's ``rot_axis``. STOP maps to
the zero vector; what the hierarchy does on STOP is defined in
:class:`~dexhier.modules.hierarchical.HierarchicalPolicy` (the skill action is replaced by zero,
so the PD targets are held).

Example:
    >>> import torch
    >>> axis_index_to_vector(torch.tensor([0, 5, STOP_INDEX]))
    tensor([[ 1.,  0.,  0.],
            [ 0.,  0., -1.],
            [ 0.,  0.,  0.]])
"""

from __future__ import annotations

import torch

PLAN_AXIS_NAMES: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z", "STOP")
NUM_PLAN_AXES = len(PLAN_AXIS_NAMES)
STOP_INDEX = PLAN_AXIS_NAMES.index("STOP")
NUM_ROTATION_AXES = STOP_INDEX  # the six rotating choices come first


def axis_vectors(*, dtype: torch.dtype = torch.float32, device=None) -> torch.Tensor:
    """``[7, 3]`` table of unit axes in :data:`PLAN_AXIS_NAMES` order (STOP row is zero)."""
    eye = torch.eye(3, dtype=dtype, device=device)
    # `+ 0.0` turns -0.0 into 0.0 so printed tables read cleanly.
    rows = torch.stack([eye, -eye + 0.0], dim=1).reshape(6, 3)  # +x, -x, +y, -y, +z, -z
    return torch.cat([rows, torch.zeros(1, 3, dtype=dtype, device=device)], dim=0)


def axis_index_to_vector(index: torch.Tensor, *, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """Map planner indices ``[...]`` (int) to axis vectors ``[..., 3]``."""
    return axis_vectors(dtype=dtype, device=index.device)[index.long()]
