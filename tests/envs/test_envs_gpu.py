"""CUDA-only checks of the envs: graph capture of the control step and the reset (skipped without CUDA)."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from dexhier.envs import (
    RandomizationConfig,
    ReorientConfig,
    ReorientEnv,
    RotationConfig,
    RotationEnv,
    SceneConfig,
)

pytestmark = pytest.mark.gpu

SCENE = SceneConfig(objects=("tennis_ball", "cylinder_square"))


def _env(cls, cfg_cls, **kw):
    return cls(cfg_cls(num_worlds=64, device="cuda", grasp_cache=None, scene=SCENE, **kw))


def test_graph_matches_eager():
    """The captured step computes what the eager step computes (same seed, same actions)."""
    quiet = RandomizationConfig(push_prob=0.0)
    envs = [_env(RotationEnv, RotationConfig, use_graph=g, randomization=quiet, joint_noise=0.0) for g in (True, False)]
    tds = [e.reset() for e in envs]
    # the graph env's warm-ups advanced its generator: give both the same start state
    envs[1].sim.data.qpos.copy_(envs[0].sim.data.qpos)
    envs[1]._target.copy_(envs[0]._target)
    envs[1]._init_qpos.copy_(envs[0]._init_qpos)
    envs[1].sim.data.ctrl.copy_(envs[0].sim.data.ctrl)
    envs[1].sim.data.qvel.zero_()
    envs[0].sim.data.qvel.zero_()
    for name in ("body_mass", "body_inertia", "body_ipos", "geom_friction", "actuator_gainprm",
                 "actuator_biasprm", "body_invweight0", "dof_invweight0", "body_subtreemass"):
        getattr(envs[1].sim.model, name).copy_(getattr(envs[0].sim.model, name))
    gen = torch.Generator(device="cuda").manual_seed(1)
    for _ in range(5):
        action = torch.rand(64, 16, generator=gen, device="cuda") * 2 - 1
        outs = []
        for e, td in zip(envs, tds, strict=True):
            td["action"] = action.clone()
            outs.append(e.step(td)["next"])
    err = (outs[0]["object_pos"] - outs[1]["object_pos"]).abs().max().item()
    assert err < 2e-3, err
    assert torch.allclose(outs[0]["joint_target"], outs[1]["joint_target"], atol=1e-5)


def test_specs_and_rollout_on_cuda():
    for cls, cfg_cls in ((RotationEnv, RotationConfig), (ReorientEnv, ReorientConfig)):
        env = _env(cls, cfg_cls)
        check_env_specs(env)
        td = env.rollout(20, break_when_any_done=False)
        assert td.device.type == "cuda"
        assert torch.isfinite(td["next", "reward"]).all()


def test_partial_reset_on_cuda():
    env = _env(RotationEnv, RotationConfig)
    td = env.reset()
    td["action"] = torch.zeros(64, 16, device="cuda")
    env.step(td)
    before = env.sim.data.qpos.clone()
    mask = torch.zeros(64, 1, dtype=torch.bool, device="cuda")
    mask[::3] = True
    env.reset(td.set("_reset", mask))
    after = env.sim.data.qpos
    keep = ~mask[:, 0]
    assert torch.equal(after[keep], before[keep])
    assert not torch.equal(after[~keep], before[~keep])


def test_depth_inside_the_captured_step():
    """The depth image the graph produced equals an eager render of the same state."""
    env = _env(RotationEnv, RotationConfig, depth=True)
    td = env.reset()
    for _ in range(3):  # plain steps: no auto-reset may change the state after the last one
        td["action"] = torch.zeros(64, 16, device="cuda")
        td = env.step(td)["next"]
    from_graph = td["depth"]
    assert (from_graph > 0).any(dim=(-1, -2, -3)).float().mean() > 0.9  # objects are in view
    env.sim.kinematics()
    eager = env.camera.render().clone()
    torch.testing.assert_close(from_graph, eager)


def test_partial_reset_graph_draws_only_its_worlds():
    """The captured reset renders (and noises) only the reset worlds' depth; the others keep
    their image bit for bit (with noise on, a redraw would change it)."""
    from dexhier.render import DepthNoiseConfig

    env = _env(RotationEnv, RotationConfig, depth=True, depth_noise=DepthNoiseConfig(gaussian_std=0.002))
    td = env.reset()
    td["action"] = torch.zeros(64, 16, device="cuda")
    stepped = env.step(td)["next"]
    mask = (torch.arange(64, device="cuda") % 2 == 0).unsqueeze(-1)
    env.reset(stepped.clone().set("_reset", mask))
    after = env.camera.depth.clone()  # the env's own buffer: the merge would hide a redraw
    keep = ~mask.squeeze(-1)
    torch.testing.assert_close(after[keep], stepped["depth"][keep], rtol=0, atol=0)
    env.sim.kinematics()
    full = env.camera.render().clone()  # an eager render of every world's current state
    assert torch.equal(after[~keep] > 0, full[~keep] > 0)  # the same object pixels, other noise
