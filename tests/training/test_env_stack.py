"""The env stack's own transforms: TorchRL's results, with no host read of a tensor."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import CatFrames, ObservationNorm

from dexhier.training.env_stack import JointScaling, MaskedResetCatFrames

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


def _frames(cls):
    return cls(N=4, dim=-2, in_keys=["x"], out_keys=["h"])


def test_masked_reset_cat_frames_matches_cat_frames_through_partial_resets():
    gen = torch.Generator().manual_seed(0)
    ours, theirs = _frames(MaskedResetCatFrames), _frames(CatFrames)
    for step in range(12):
        x = torch.randn(6, 1, 3, generator=gen)
        reset = torch.ones(6, dtype=torch.bool) if step == 0 else torch.rand(6, generator=gen) < 0.3
        if step == 5:
            reset[:] = False  # a reset call with no row reset
        outs = []
        for t in (ours, theirs):
            td = TensorDict({"x": x.clone()}, [6])
            outs.append((t._call(td, _reset=reset) if step % 3 == 0 else t._call(td))["h"])
        torch.testing.assert_close(outs[0], outs[1])


def test_masked_reset_cat_frames_resets_without_host_reads():
    ours, theirs = _frames(MaskedResetCatFrames), _frames(CatFrames)
    td = TensorDict({"x": torch.zeros(6, 1, 3)}, [6])
    for t in (ours, theirs):
        t._call(td.clone(), _reset=torch.ones(6, dtype=torch.bool))  # materialises the buffer
        t.to("meta")
    reset = torch.zeros(6, dtype=torch.bool, device="meta")
    assert ours._call(td.to("meta"), _reset=reset)["h"].shape == (6, 4, 3)
    with pytest.raises((RuntimeError, NotImplementedError)):
        theirs._call(td.to("meta"), _reset=reset)


def test_masked_reset_cat_frames_refuses_other_padding():
    with pytest.raises(ValueError, match="padding='same'"):
        MaskedResetCatFrames(N=2, dim=-2, in_keys=["x"], out_keys=["h"], padding="constant")
