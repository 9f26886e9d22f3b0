"""The env's depth camera against a MuJoCo ray-cast of the same hand + object scene."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from dexhier.envs import RotationConfig, RotationEnv, SceneConfig
from dexhier.render import DepthNoiseConfig, depth_metrics, raycast_depth

N = 12
# Shapes whose collision hull (what the ray cast sees) is exactly the render mesh; a round
# object's 64-vertex hull lies up to ~1.5 mm inside its render mesh, which would be measured
# as renderer error (the renderer draws the render mesh).
SCENE = SceneConfig(objects=("cylinder_tall", "soft_cube", "cylinder_short"))


@pytest.fixture(scope="module")
def env() -> RotationEnv:
    return RotationEnv(RotationConfig(num_worlds=N, scene=SCENE, depth=True))


def _reference(env: RotationEnv, w: int, *, with_hand: bool = True) -> np.ndarray:
    scene, sim = env.scene, env.sim
    mjm = scene.use_variant(int(sim.variant_ids[w]))
    mjm.geom_rgba[scene.hand_geoms, 3] = 1.0 if with_hand else 0.0  # mj_ray skips invisible geoms
    d = mujoco.MjData(mjm)
    d.qpos[:] = sim.data.qpos[w].double().numpy()
    mujoco.mj_kinematics(mjm, d)
    cam = env.camera.renderer.camera
    return raycast_depth(mjm, d, cam_pos=cam.pos[w].numpy(), cam_rot=cam.rot[w].numpy(),
                         intrinsics=cam.intrinsics[w].numpy(), height=64, width=64,
                         object_geoms=scene.object_geoms)


def test_depth_matches_ray_casting_with_finger_occlusion(env):
    env.set_seed(0)  # fixed grasps and actions: the amount of finger occlusion is reproducible
    torch.manual_seed(0)
    td = env.rollout(4, break_when_any_done=False)
    depth = td["next", "depth"][:, -1, 0].numpy()
    hidden = 0
    for w in range(N):
        ref = _reference(env, w)
        m = depth_metrics(depth[w], ref)
        assert m["ref_pixels"] > 100, "the object should be in view"
        assert m["iou"] >= 0.95, (w, m)
        assert m["median_abs_err_mm"] <= 2.0, (w, m)
        hidden += int(((_reference(env, w, with_hand=False) > 0) & (ref == 0)).sum())
    env.scene.mjm.geom_rgba[env.scene.hand_geoms, 3] = 1.0
    assert hidden > 20, "some fingers must hide part of the object for this test to mean anything"


def test_depth_right_after_a_reset_uses_the_new_hand_pose(env):
    env.set_seed(1)
    env.rollout(3, break_when_any_done=False)  # the hands move away from their reset poses
    td = env.reset()
    depth = td["depth"][:, 0].numpy()
    for w in range(N):
        m = depth_metrics(depth[w], _reference(env, w))
        assert m["iou"] >= 0.95, (w, m)


def test_depth_spec_noise_and_reset(env):
    check_env_specs(env)
    noisy = RotationEnv(RotationConfig(num_worlds=2, scene=SCENE, depth=True,
                                       depth_noise=DepthNoiseConfig(frame_failure_prob=1.0)))
    td = noisy.reset()
    assert td["depth"].shape == (2, 1, 64, 64)
    assert (td["depth"] == 0).all()  # every frame failed
    td = env.reset()
    fov = env.camera.renderer.camera.hfov_deg.clone()
    env.reset(td.set("_reset", torch.tensor([[True], [False]] * (N // 2))))
    new = env.camera.renderer.camera.hfov_deg
    assert torch.equal(new[1::2], fov[1::2]) and not torch.equal(new[::2], fov[::2])


def test_partial_reset_draws_only_the_reset_worlds():
    """A partial reset renders (and noises) only its worlds: the others keep their step's image,
    and the reset worlds' images are those a full render of their new state gives."""
    noisy = RotationEnv(RotationConfig(num_worlds=4, scene=SCENE, depth=True, seed=3,
                                       depth_noise=DepthNoiseConfig(gaussian_std=0.002)))  # fmt: skip
    td = noisy.reset()
    td["action"] = torch.zeros(4, 16)
    stepped = noisy.step(td)["next", "depth"].clone()
    mask = torch.tensor([True, False, True, False])
    noisy._reset_mask.copy_(mask)
    noisy._run_reset()
    after = noisy.camera.depth.clone()
    assert torch.equal(after[~mask], stepped[~mask])  # untouched, noise included
    assert not torch.equal(after[mask], stepped[mask])
    clean = noisy.camera.renderer.render(noisy.sim.d.geom_xpos, noisy.sim.d.geom_xmat, noisy.camera._pos,
                                         noisy.camera._quat, noisy.camera._variant).clone()  # fmt: skip
    drawn = after[mask] > 0
    assert torch.equal(drawn, clean[mask] > 0)  # the same object pixels, with noise on their depth
    assert 0 < (after[mask] - clean[mask])[drawn].abs().median() < 0.01
