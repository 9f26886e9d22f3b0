"""The env stack's joint scaling: HORA's [-1, 1] mapping, with no host read of a tensor."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import ObservationNorm

from dexhier.objectives.env_stack import JointScaling

LO, HI = torch.tensor([-0.5, 0.0, -1.0]), torch.tensor([0.5, 2.0, 0.0])


def _scaling(cls):
    return cls(loc=(HI + LO) / 2, scale=(HI - LO) / 2, in_keys=["q"], standard_normal=True)


def test_joint_scaling_maps_the_limits_to_plus_minus_one_like_observation_norm():
    q = torch.stack([LO, HI, (LO + HI) / 2])
    out = _scaling(JointScaling)(TensorDict({"q": q}, [3]))["q"]
    torch.testing.assert_close(out, torch.tensor([[-1.0] * 3, [1.0] * 3, [0.0] * 3]))
    torch.testing.assert_close(out, _scaling(ObservationNorm)(TensorDict({"q": q}, [3]))["q"])
    assert set(_scaling(JointScaling).state_dict()) == set(_scaling(ObservationNorm).state_dict())


def test_joint_scaling_reads_no_tensor_back_to_the_host():
    """On meta tensors any host read raises: TorchRL's own transform does one per call (its
    ``standard_normal`` buffer in an ``if``), which on CUDA stalls every env step."""
    td = TensorDict({"q": torch.zeros(4, 3)}, [4]).to("meta")
    assert _scaling(JointScaling).to("meta")(td)["q"].shape == (4, 3)
    with pytest.raises((RuntimeError, NotImplementedError)):
        _scaling(ObservationNorm).to("meta")(td)


def test_joint_scaling_refuses_the_other_form():
    with pytest.raises(ValueError, match="standard_normal=True"):
        JointScaling(loc=LO, scale=HI, in_keys=["q"])
