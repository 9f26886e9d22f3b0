"""CUDA-only checks of the depth renderer (skipped without CUDA)."""

from __future__ import annotations

import pytest
import torch

pytestmark = pytest.mark.gpu


def test_fast_math_depth_matches_the_precise_kernels():
    """DepthRendererConfig.fast_math (approximate division and sqrt) keeps the image: the same
    object masks to within a few edge pixels and depths within a few 0.01 mm quanta."""
    import trimesh
    from helpers.scenes import random_states, scene_batch, toy_hand_scene

    from dexhier.render import DepthRenderer, DepthRendererConfig, sample_surface_points

    mesh = trimesh.creation.cylinder(radius=0.025, height=0.07, sections=48)
    scene = toy_hand_scene(mesh)
    b = scene_batch(scene, random_states(scene, 256, seed=2))
    images = []
    for fast in (False, None):  # None, the default, is fast math on CUDA
        r = DepthRenderer.from_mujoco(scene.model, num_worlds=256, occluder_geoms=scene.occluder_geoms,
                                      samples=[sample_surface_points(mesh, 1024)], device="cuda",
                                      config=DepthRendererConfig(fast_math=fast),
                                      generator=torch.Generator(device="cuda").manual_seed(0))  # fmt: skip
        args = [x.cuda() for x in (b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat)]
        assert r.fast_math is (fast is None)
        images.append(r.render(*args, torch.zeros(256, dtype=torch.int32, device="cuda")).clone())
    precise, fast = images
    mp, mf = precise > 0, fast > 0
    assert mp.sum() > 256 * 20  # objects are in view (about 35 pixels each on the CPU)
    assert (mp != mf).sum() <= 1e-3 * mp.sum()
    both = mp & mf
    assert (precise[both] - fast[both]).abs().max() <= 5e-5
