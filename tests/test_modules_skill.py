"""Skill networks: depth CNN, teacher, student, PPO wrapper, memory figure."""

from __future__ import annotations

import pytest
import torch
from test_modules_helpers import synthetic_obs

from dexhier.modules import (
    DepthEncoder,
    DepthEncoderConfig,
    StudentConfig,
    StudentSkill,
    TeacherConfig,
    history_bytes,
    make_skill_ppo_actor,
    make_teacher_critic,
    make_teacher_skill,
)

SMALL_STUDENT = StudentConfig(d_model=32, num_layers=1, ff_dim=64, head_hidden=(64,))


@pytest.mark.parametrize("batch", [1, 64])
def test_depth_encoder_shapes(batch):
    out = DepthEncoder(DepthEncoderConfig())(torch.rand(batch, 1, 40, 40))
    assert out.shape == (batch, 32) and out.dtype == torch.float32


@pytest.mark.parametrize("batch", [1, 64])
def test_teacher_shapes_and_critic(batch):
    td = synthetic_obs(batch)
    make_teacher_skill()(td)
    assert td["skill", "action"].shape == (batch, 16)
    z = td["skill", "z"]
    assert z.shape == (batch, 8) and bool((z.abs() <= 1).all())
    assert make_teacher_critic()(td)["state_value"].shape == (batch, 1)


def test_teacher_uses_only_last_history_steps():
    td = synthetic_obs(4)
    skill = make_teacher_skill(TeacherConfig()).eval()  # frozen input statistics
    a = skill(td.clone())["skill", "action"]
    td["history", "joint_pos"][:, :-3] += 100.0  # older than the 3-step window
    assert torch.allclose(skill(td.clone())["skill", "action"], a)
    td["history", "joint_pos"][:, -1] += 1.0
    assert not torch.allclose(skill(td)["skill", "action"], a)


def test_teacher_ppo_actor_samples_and_deterministic_mode():
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    td = synthetic_obs(8)
    actor = make_skill_ppo_actor(make_teacher_skill(), init_std=0.5)
    out = actor(td.clone())
    assert out["action"].shape == (8, 16) and out["action_log_prob"].shape == (8,)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        det = actor(td.clone())
    assert torch.equal(det["action"], det["skill", "action"])


@pytest.mark.parametrize("batch", [1, 64])
def test_student_shapes_and_window_update(batch):
    torch.manual_seed(0)
    student = StudentSkill(SMALL_STUDENT)
    td = synthetic_obs(batch)
    out = student(td)
    assert out["skill", "action"].shape == (batch, 16)
    assert out["skill", "z"].shape == (batch, 8)
    window = out["next", "history", "depth_embedding"]
    assert window.shape == (batch, 30, 32)
    # Missing state → filled with the current embedding; the newest slot is the current one.
    assert torch.allclose(window[:, -1], out["depth_embedding"])
    assert torch.allclose(window[:, 0], out["depth_embedding"])


def test_student_is_init_resets_stale_window():
    student = StudentSkill(SMALL_STUDENT).eval()
    td = synthetic_obs(2)
    td["history", "depth_embedding"] = torch.full((2, 30, 32), 7.0)
    td["is_init"] = torch.tensor([[True], [False]])
    window = student(td)["next", "history", "depth_embedding"]
    assert not torch.allclose(window[0, 0], torch.full((32,), 7.0))
    assert torch.allclose(window[1, :-1], torch.full((29, 32), 7.0))


def test_student_is_deterministic_under_seed():
    def run():
        torch.manual_seed(3)
        return StudentSkill(SMALL_STUDENT)(synthetic_obs(4))["skill", "action"]

    assert torch.equal(run(), run())


def test_embedding_history_fits_where_image_history_would_not():
    cfg = StudentConfig()
    embedding = history_bytes(16384, cfg)
    assert embedding == 16384 * 30 * 64 * 4  # 126 MB
    image = 16384 * 30 * 40 * 40 * 4
    assert embedding < 0.2e9 < 3e9 < image


def test_config_errors_are_clear():
    with pytest.raises(ValueError, match="divisible"):
        StudentConfig(d_model=30, num_heads=4)
    with pytest.raises(ValueError, match="priv_dim"):
        TeacherConfig(priv_dim=0)
    with pytest.raises(ValueError, match="activation"):
        TeacherConfig(activation="swish!")


@pytest.mark.parametrize("num_layers", [1, 2])
def test_sequence_encoder_last_block_reads_only_the_summary_token(num_layers):
    # the last block runs token 0 alone; it must give what the full block gives for token 0,
    # and the same gradients, or trained checkpoints would act differently
    from dexhier.modules import SequenceEncoder

    torch.manual_seed(0)  # float64, so that the two orders of summation agree to ~1e-12
    enc = SequenceEncoder(in_dim=12, max_steps=30, context_dim=3, d_model=32, num_heads=4,
                          num_layers=num_layers).double()
    seq, ctx = torch.randn(5, 30, 12, dtype=torch.float64), torch.randn(5, 3, dtype=torch.float64)

    def full(seq, ctx):  # every block on every token, as before the shortcut
        x = torch.cat([enc.summary.expand(5, 1, -1) + enc.context(ctx).unsqueeze(1),
                       enc.embed(seq) + enc.position], dim=1)
        for block in enc.blocks:
            x = block(x)
        return enc.norm(x[:, 0])

    out, ref = enc(seq, ctx), full(seq, ctx)
    assert out.shape == (5, 32)
    torch.testing.assert_close(out, ref, rtol=0, atol=1e-12)
    grads = [torch.autograd.grad(f(seq, ctx).square().sum(), list(enc.parameters())) for f in (enc, full)]
    for a, b in zip(*grads, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-12)
    assert any(g.abs().sum() > 0 for g in grads[0])
