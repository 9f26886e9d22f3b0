"""Skill networks: depth CNN, teacher, student, PPO wrapper, memory figure."""

from __future__ import annotations

import pytest
import torch
from helpers.obs import synthetic_obs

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
    enc = SequenceEncoder(in_dim=12, max_steps=30, d_model=32, num_heads=4, num_layers=num_layers).double()
    seq = torch.randn(5, 30, 12, dtype=torch.float64)

    def full(seq):  # every block on every token, as before the shortcut
        x = torch.cat([enc.summary.expand(5, 1, -1), enc.embed(seq) + enc.position], dim=1)
        for block in enc.blocks:
            x = block(x)
        return enc.norm(x[:, 0])

    out, ref = enc(seq), full(seq)
    assert out.shape == (5, 32)
    torch.testing.assert_close(out, ref, rtol=0, atol=1e-12)
    grads = [torch.autograd.grad(f(seq).square().sum(), list(enc.parameters())) for f in (enc, full)]
    for a, b in zip(*grads, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-12)
    assert any(g.abs().sum() > 0 for g in grads[0])


AXES_AND_STOP = torch.cat([torch.eye(3), -torch.eye(3), torch.zeros(1, 3)])  # ±x, ±y, ±z, STOP's zero axis


def test_student_z_ignores_the_commanded_axis_and_its_action_does_not():
    """z_t comes from the axis-free encoder: every axis (and STOP's zero vector) gives the same
    z, so the planner can read it before choosing; the action head does read the axis."""
    torch.manual_seed(0)
    student = StudentSkill(SMALL_STUDENT).eval()
    obs = synthetic_obs(5)
    outs = [student(obs.clone().set("rot_axis", axis.expand(5, 3))) for axis in AXES_AND_STOP]
    for out in outs[1:]:
        torch.testing.assert_close(out["skill", "z"], outs[0]["skill", "z"], rtol=0, atol=0)
        torch.testing.assert_close(out["skill", "encoding"], outs[0]["skill", "encoding"], rtol=0, atol=0)
        assert not torch.allclose(out["skill", "action"], outs[0]["skill", "action"])
    assert not {"rot_axis"} & set(student.latent_in_keys)
    # the two halves are the forward pass: latent needs no axis, act adds it
    half = student.latent(obs.clone().exclude("rot_axis"))
    assert torch.equal(half["skill", "z"], outs[0]["skill", "z"])
    act = student.act(half.set("rot_axis", AXES_AND_STOP[0].expand(5, 3)))
    assert torch.equal(act["skill", "action"], outs[0]["skill", "action"])
    with pytest.raises(KeyError, match="latent"):
        student.act(obs.clone())


def test_a_student_with_an_axis_conditioned_encoder_is_refused_on_load():
    student = StudentSkill(SMALL_STUDENT)
    state = student.state_dict()
    state["encoder.context.weight"] = torch.zeros(SMALL_STUDENT.d_model, 3)
    with pytest.raises(ValueError, match="axis-conditioned encoder"):
        student.load_state_dict(state)
    student.load_state_dict(student.state_dict())  # its own state loads


def test_teacher_halves_give_its_forward_and_z_ignores_the_axis():
    torch.manual_seed(0)
    skill = make_teacher_skill().eval()
    obs = synthetic_obs(4)
    full = skill(obs.clone())
    half = skill.latent(obs.select("priv_info"))
    assert torch.equal(half["skill", "z"], full["skill", "z"])
    act = skill.act(obs.clone().update(half))
    assert torch.equal(act["skill", "action"], full["skill", "action"])
    zs = [skill(obs.clone().set("rot_axis", axis.expand(4, 3)))["skill", "z"] for axis in AXES_AND_STOP]
    assert all(torch.equal(z, zs[0]) for z in zs)
    with pytest.raises(KeyError, match="latent"):
        skill.act(obs.clone())


# make_teacher_skill(TeacherConfig()) under torch.manual_seed(0): its parameter layout, and what
# it computed (one training-mode call to update its input statistics, then eval) when the
# teacher was a plain TensorDictModule; a checkpoint trained with that one must load and act alike.
TEACHER_STATE_SHAPES = {
    "module.extrinsics.0.weight": (256, 9), "module.extrinsics.0.bias": (256,),
    "module.extrinsics.2.weight": (128, 256), "module.extrinsics.2.bias": (128,),
    "module.extrinsics.4.weight": (8, 128), "module.extrinsics.4.bias": (8,),
    "module.actor.0.weight": (512, 107), "module.actor.0.bias": (512,),
    "module.actor.2.weight": (256, 512), "module.actor.2.bias": (256,),
    "module.actor.4.weight": (128, 256), "module.actor.4.bias": (128,),
    "module.actor.6.weight": (16, 128), "module.actor.6.bias": (16,),
    "module.obs_norm.mean": (96,), "module.obs_norm.var": (96,), "module.obs_norm.count": (),
}  # fmt: skip
TEACHER_ACTION_ROW0 = [
    -0.14902719855308533, -0.18462421000003815, 0.24990157783031464, 0.1653497815132141,
    -0.025303296744823456, -0.09538949280977249, 0.1233796775341034, 0.1292722374200821,
    0.0926729217171669, 0.06899890303611755, 0.11263753473758698, 0.11792716383934021,
    0.02051447331905365, -0.0990532636642456, 0.13273672759532928, 0.19511915743350983,
]  # fmt: skip
TEACHER_Z_ROW0 = [
    0.07712476700544357, 0.009623320773243904, -0.020070308819413185, 0.02083805948495865,
    0.18818897008895874, -0.10326720029115677, -0.145844966173172, -0.13832710683345795,
]  # fmt: skip


def test_teacher_parameters_and_outputs_are_those_of_the_plain_module():
    from tensordict.nn import TensorDictModule

    torch.manual_seed(0)
    skill = make_teacher_skill(TeacherConfig())
    assert isinstance(skill, TensorDictModule)  # the stages reach its net as skill.module
    assert {k: tuple(v.shape) for k, v in skill.state_dict().items()} == TEACHER_STATE_SHAPES
    skill.train()
    skill(synthetic_obs(4, seed=0))  # one update of the running input statistics
    skill.eval()
    out = skill(synthetic_obs(4, seed=1))
    torch.testing.assert_close(out["skill", "action"][0], torch.tensor(TEACHER_ACTION_ROW0), rtol=0, atol=1e-6)
    torch.testing.assert_close(out["skill", "z"][0], torch.tensor(TEACHER_Z_ROW0), rtol=0, atol=1e-6)
    assert float(out["skill", "action"].sum()) == pytest.approx(2.35309100151062, abs=1e-5)
    assert float(out["skill", "z"].sum()) == pytest.approx(-0.7774728536605835, abs=1e-5)
    # a state_dict saved from the module loads into a fresh one, which then acts the same
    fresh = make_teacher_skill(TeacherConfig())
    fresh.load_state_dict(skill.state_dict())
    assert torch.equal(fresh.eval()(synthetic_obs(4, seed=1))["skill", "action"], out["skill", "action"])
