"""Renderer API: determinism, input layouts (torch and Warp), validation, noise, sampler."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
import warp as wp
from helpers.scenes import random_states, scene_batch, toy_hand_scene

from dexhier.render import (
    CameraConfig,
    DepthNoise,
    DepthNoiseConfig,
    DepthRenderer,
    DepthRendererConfig,
    OccluderSet,
    occluders_from_mujoco,
    sample_surface_points,
)


@pytest.fixture(scope="module")
def setup():
    mesh = trimesh.creation.cylinder(radius=0.025, height=0.07, sections=48)
    scene = toy_hand_scene(mesh)
    samples = [sample_surface_points(mesh, 800), sample_surface_points(mesh.copy().apply_scale(0.8), 600)]
    qpos = random_states(scene, 6, seed=1)
    return scene, samples, scene_batch(scene, qpos)


def _renderer(scene, samples, seed: int) -> DepthRenderer:
    gen = torch.Generator().manual_seed(seed)
    return DepthRenderer.from_mujoco(scene.model, num_worlds=6, occluder_geoms=scene.occluder_geoms,
                                     samples=samples, generator=gen)  # fmt: skip


def test_deterministic_for_fixed_seed(setup) -> None:
    scene, samples, b = setup
    variant = torch.tensor([0, 1, 0, 1, 0, 1])
    a = _renderer(scene, samples, 7).render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, variant).clone()
    r = _renderer(scene, samples, 7)
    out = r.render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, variant)
    assert torch.equal(a, out)
    again = r.render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, variant)
    assert again.data_ptr() == out.data_ptr() and torch.equal(a, again)  # z-buffer restored
    other = _renderer(scene, samples, 8).render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, variant)
    assert not torch.equal(a, other)  # another camera draw


def test_warp_arrays_in_mujoco_warp_layout(setup) -> None:
    scene, samples, b = setup
    r = _renderer(scene, samples, 0)
    variant = torch.zeros(6, dtype=torch.int32)
    ref = r.render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, variant).clone()
    xpos = wp.array(b.geom_xpos.numpy(), dtype=wp.vec3)
    xmat = wp.array(b.geom_xmat.numpy(), dtype=wp.mat33)
    body_pos = wp.array(np.repeat(b.obj_pos.numpy()[:, None], 2, 1), dtype=wp.vec3)
    quat = wp.array(b.obj_quat.numpy(), dtype=wp.quat)  # MJWarp stores wxyz in wp.quat
    out = r.render(xpos, xmat, body_pos[:, 1], quat, wp.array(variant.numpy(), dtype=wp.int32))
    assert torch.equal(ref, out)


def test_variant_changes_image(setup) -> None:
    scene, samples, b = setup
    r = _renderer(scene, samples, 0)
    a = r.render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, torch.zeros(6, dtype=torch.int32)).clone()
    c = r.render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, torch.ones(6, dtype=torch.int32))
    assert (c > 0).sum() < (a > 0).sum()  # the smaller variant covers fewer pixels
    bad = r.render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, torch.full((6,), 5, dtype=torch.int32))
    assert bad.abs().sum() == 0 and r.invalid_variants() == 6


def test_input_validation(setup) -> None:
    scene, samples, b = setup
    r = _renderer(scene, samples, 0)
    v = torch.zeros(6, dtype=torch.int32)
    with pytest.raises(ValueError, match="obj_pos"):
        r.render(b.geom_xpos, b.geom_xmat, b.obj_pos[:3], b.obj_quat, v)
    with pytest.raises(ValueError, match="float32"):
        r.render(b.geom_xpos, b.geom_xmat, b.obj_pos.double(), b.obj_quat, v)
    with pytest.raises(ValueError, match="geom_xpos"):
        r.render(None, b.geom_xmat, b.obj_pos, b.obj_quat, v)
    with pytest.raises(ValueError, match="splat_scale"):
        DepthRendererConfig(splat_scale=5.0)
    with pytest.raises(ValueError, match="hfov_deg"):
        CameraConfig(hfov_deg=(80.0, 70.0))
    mesh_geom = scene.object_geoms[0]
    with pytest.raises(ValueError, match="boxes, capsules or spheres"):
        occluders_from_mujoco(scene.model, [mesh_geom])
    with pytest.raises(ValueError, match="unknown occluder"):
        OccluderSet.from_lists(["cone"], [[0.1]])


def test_camera_reset_mask() -> None:
    from dexhier.render import PinholeCamera

    cam = PinholeCamera(CameraConfig(), num_worlds=4)
    before = (cam.pos.clone(), cam.rot.clone(), cam.hfov_deg.clone())
    cam.reset(torch.tensor([True, False, True, False]))
    assert torch.equal(cam.pos[1], before[0][1]) and torch.equal(cam.rot[3], before[1][3])
    assert not torch.equal(cam.pos[0], before[0][0])
    assert ((cam.hfov_deg >= 70.0) & (cam.hfov_deg <= 76.0)).all()
    eye = cam.rot @ cam.rot.transpose(1, 2)
    torch.testing.assert_close(eye, torch.eye(3).expand(4, 3, 3), atol=1e-5, rtol=0)


def test_camera_refuses_a_generator_on_another_device() -> None:
    from dexhier.render import PinholeCamera

    # "meta" stands in for CUDA here: the check runs before anything is drawn
    with pytest.raises(ValueError, match=r"generator is on cpu but the camera on meta.*torch.Generator"):
        PinholeCamera(CameraConfig(), num_worlds=4, device="meta", generator=torch.Generator())


def test_noise_off_by_default_and_seeded() -> None:
    depth = torch.zeros(3, 1, 8, 8)
    depth[:, :, 2:6, 2:6] = 0.3
    clean = depth.clone()
    DepthNoise(DepthNoiseConfig(), num_worlds=3, height=8, width=8).apply(depth)
    assert torch.equal(depth, clean)
    cfg = DepthNoiseConfig(gaussian_std=0.002, scale_std=0.01, offset_std=0.003, dropout_prob=0.2,
                           false_positive_prob=0.05, frame_failure_prob=0.0)  # fmt: skip
    outs = []
    for _ in range(2):
        n = DepthNoise(cfg, num_worlds=3, height=8, width=8, generator=torch.Generator().manual_seed(4))
        n.reset()
        outs.append(n.apply(clean.clone()))
    assert torch.equal(outs[0], outs[1]) and not torch.equal(outs[0], clean)
    assert ((outs[0] == 0) & (clean > 0)).any()  # dropout
    assert ((outs[0] > 0) & (clean == 0)).any()  # false positives
    fail = DepthNoise(DepthNoiseConfig(frame_failure_prob=1.0), num_worlds=3, height=8, width=8)
    assert fail.apply(clean.clone()).abs().sum() == 0


def test_sampler_is_deterministic_and_even() -> None:
    mesh = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    a, b = sample_surface_points(mesh, 400, seed=2), sample_surface_points(mesh, 400, seed=2)
    assert np.array_equal(a.points, b.points) and a.spacing == b.spacing
    assert np.allclose(np.linalg.norm(a.normals, axis=1), 1.0, atol=1e-5)
    assert a.spacing < 2.0 * np.sqrt(mesh.area / 400)
    assert (a.clips[:, 0, 3] < 1.0).any()  # box edges produce clip lines


def test_samples_come_grouped_by_facing_so_gpu_warps_cull_together():
    from dexhier.render.sampling import facing_order, sample_surface_points

    s = sample_surface_points(trimesh.creation.icosphere(radius=0.03), 1024, seed=0)
    cam = np.array([0.0, 0.0, 0.3], dtype=np.float32)
    back = np.einsum("ij,ij->i", s.normals, s.points - cam) >= 0.0  # faces away from the camera
    warps = back.reshape(-1, 32)
    # about half the sphere faces away: sorted, ~half of the 32-sample warps are entirely culled
    assert warps.all(axis=1).mean() >= 0.4, warps.all(axis=1).mean()
    perm = facing_order(np.random.default_rng(0).normal(size=(100, 3)))
    assert sorted(perm.tolist()) == list(range(100))


def test_fast_math_kernels_compile_and_are_refused_off_cuda(setup) -> None:
    """The fast-math kernels are the same code in their own module: on the CPU (which has no
    fast-math mode) they give the same image; the option itself is refused there."""
    from dexhier.render import kernels as K

    scene, samples, b = setup
    variant = torch.tensor([0, 1, 0, 1, 0, 1])
    r = _renderer(scene, samples, 3)
    assert r.fast_math is False and r._splat is K.splat_objects  # the default is precise on the CPU
    ref = r.render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, variant).clone()
    r._splat, r._resolve = K.splat_objects_fast_math, K.resolve_fast_math
    assert torch.equal(r.render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, variant), ref)
    with pytest.raises(ValueError, match="fast_math"):
        DepthRenderer.from_mujoco(scene.model, num_worlds=6, occluder_geoms=scene.occluder_geoms, samples=samples,
                                  config=DepthRendererConfig(fast_math=True))  # fmt: skip


def test_max_depth_is_a_far_clip(setup) -> None:
    scene, samples, b = setup
    variant = torch.zeros(6, dtype=torch.int32)

    def render(max_depth: float) -> torch.Tensor:
        cfg = DepthRendererConfig(camera=CameraConfig(pos_std=0.0, rot_std=0.0), max_depth=max_depth)
        r = DepthRenderer.from_mujoco(scene.model, num_worlds=6, occluder_geoms=scene.occluder_geoms,
                                      samples=samples, config=cfg)  # fmt: skip
        return r.render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, variant).clone()

    full = render(10.0)
    near, far = full[full > 0].min().item(), full.max().item()
    cut = 0.5 * (near + far)
    clipped = render(cut)
    assert (clipped[clipped > 0] <= cut).all() and (clipped > 0).sum() < (full > 0).sum()
    kept = (full > 0) & (full <= cut - 1e-3)  # surfaces well inside the clip are drawn as before
    torch.testing.assert_close(clipped[kept], full[kept])


def test_noise_masks_must_name_every_world() -> None:
    noise = DepthNoise(DepthNoiseConfig(gaussian_std=0.01), num_worlds=4, height=8, width=8)
    for bad in (torch.tensor([True]), torch.ones(4, 1, dtype=torch.bool), torch.ones(4)):
        with pytest.raises(ValueError, match=r"bool tensor of shape \(4,\)"):
            noise.reset(bad)
        with pytest.raises(ValueError, match=r"bool tensor of shape \(4,\)"):
            noise.apply(torch.zeros(4, 1, 8, 8), bad)


def test_noise_scale_and_offset_hold_for_an_episode_and_have_their_std() -> None:
    n = 4000
    noise = DepthNoise(DepthNoiseConfig(scale_std=0.05, offset_std=0.01), num_worlds=n, height=2, width=2,
                       generator=torch.Generator().manual_seed(0))  # fmt: skip
    noise.reset()
    depth = torch.full((n, 1, 2, 2), 0.3)
    first, second = noise.apply(depth.clone()), noise.apply(depth.clone())
    assert torch.equal(first, second)  # per-episode terms: the same in every frame until a reset
    torch.testing.assert_close(noise.scale.std().item(), 0.05, rtol=0.05, atol=0)
    torch.testing.assert_close(noise.offset.std().item(), 0.01, rtol=0.05, atol=0)
    mask = torch.arange(n) % 2 == 0
    before = noise.scale.clone()
    noise.reset(mask)
    assert torch.equal(noise.scale[~mask], before[~mask]) and not torch.equal(noise.scale[mask], before[mask])


def test_the_env_camera_is_horas_centre_crop_at_its_position() -> None:
    import math

    from dexhier.envs.config import HORA_DEPTH_CAMERA, InHandConfig
    from dexhier.render import PinholeCamera

    assert InHandConfig().depth_renderer.camera == HORA_DEPTH_CAMERA
    cfg = HORA_DEPTH_CAMERA
    assert cfg.position == (0.14, 0.16, 0.81) and (cfg.height, cfg.width) == (64, 64)  # the nominal camera
    # a 40 px centre crop of an 80 px image with FOV U(70°, 76°): half the image-plane width
    crop = [2 * math.degrees(math.atan(0.5 * math.tan(math.radians(f) / 2))) for f in (70.0, 76.0)]
    assert cfg.hfov_deg == pytest.approx(tuple(crop)) and 38.0 < crop[0] < crop[1] < 43.0
    cam = PinholeCamera(cfg, num_worlds=64)
    fx = 0.5 * cfg.width / torch.tan(torch.deg2rad(cam.hfov_deg) / 2)
    torch.testing.assert_close(cam.intrinsics[:, 0], fx)
    assert ((cam.hfov_deg >= crop[0] - 1e-4) & (cam.hfov_deg <= crop[1] + 1e-4)).all()
    assert (cam.pos - torch.tensor(cfg.position)).norm(dim=-1).max() < 6 * cfg.pos_std
