"""Renderer vs. MuJoCo ray casting (mj_multiRay) on a toy hand scene, 64x64, with occlusion.

Acceptance per object: IoU >= 0.95 and median |depth error| <= 2 mm pooled over the poses, and
per pose a median error <= 2 mm. The primitives, drawn with 1,500 surfels, must also reach IoU
>= 0.95 in every pose with >= 40 visible object pixels (the fingers hide about half the object;
a 10-pixel sliver cannot carry a 5 % tolerance). The library objects are drawn with the envs'
own surfel count; there single small masks lose a few silhouette pixels (per-pose IoU down to
~0.93 at 1,024 surfels on 40-50 pixel masks), so they are held to the pooled bound.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
from helpers.scenes import random_states, reference_depth, scene_batch, toy_hand_scene

from dexhier.envs.config import InHandConfig
from dexhier.render import (
    CameraConfig,
    DepthRenderer,
    DepthRendererConfig,
    OccluderSet,
    depth_metrics,
    sample_surface_points,
)

NUM_POSES = 8
MIN_PIXELS_FOR_IOU = 40
PRIMITIVES = {
    "sphere": lambda: trimesh.creation.icosphere(radius=0.03, subdivisions=4),
    "cylinder": lambda: trimesh.creation.cylinder(radius=0.025, height=0.07, sections=64),
    "box": lambda: trimesh.creation.box(extents=(0.05, 0.05, 0.05)),
    "capsule": lambda: trimesh.creation.capsule(height=0.04, radius=0.02),
}


def _check_object(mesh: trimesh.Trimesh, seed: int, *, points: int, per_pose_iou: bool) -> None:
    cam = CameraConfig()  # randomized FOV and camera pose noise, as in training
    scene = toy_hand_scene(mesh, camera=cam)
    samples = sample_surface_points(mesh, points)
    cfg = DepthRendererConfig(camera=cam)
    r = DepthRenderer.from_mujoco(
        scene.model, num_worlds=NUM_POSES, occluder_geoms=scene.occluder_geoms,
        samples=[samples], config=cfg,
    )  # fmt: skip
    qpos = random_states(scene, NUM_POSES, seed=seed, curl=(-0.2, 0.25))
    b = scene_batch(scene, qpos)
    variant = torch.zeros(NUM_POSES, dtype=torch.int64)
    depth = r.render(b.geom_xpos, b.geom_xmat, b.obj_pos, b.obj_quat, variant).numpy()[:, 0]
    ref = reference_depth(scene, qpos, r.camera)
    pooled = depth_metrics(depth, ref)
    print(f"pooled over {NUM_POSES} poses: {pooled}")
    assert pooled["iou"] >= 0.95 and pooled["median_abs_err_mm"] <= 2.0, pooled
    for w in range(NUM_POSES):
        m = depth_metrics(depth[w], ref[w])
        assert m["median_abs_err_mm"] <= 2.0, f"pose {w}: {m}"
        # one pixel is > 5 % of a mask smaller than 20 pixels: judge IoU on visible objects
        if per_pose_iou and m["ref_pixels"] >= MIN_PIXELS_FOR_IOU:
            assert m["iou"] >= 0.95, f"pose {w}: {m}"
    # the fingers really hide part of the object in these poses
    bare = DepthRenderer(num_worlds=NUM_POSES, samples=[samples], occluders=OccluderSet.empty(), config=cfg)
    unoccluded = bare.render(None, None, b.obj_pos, b.obj_quat, variant).numpy()[:, 0]
    hidden = int(((unoccluded > 0) & (depth == 0)).sum())
    print(f"hidden by the hand: {hidden} of {int((unoccluded > 0).sum())} object pixels")
    assert hidden > 20


@pytest.mark.parametrize("name", sorted(PRIMITIVES))
def test_primitive_objects_match_raycast(name: str) -> None:
    _check_object(PRIMITIVES[name](), seed=3, points=1500, per_pose_iou=True)


def test_env_objects_match_raycast() -> None:
    objects = pytest.importorskip("dexhier.envs.objects")
    for name in objects.ALL_OBJECTS:
        _check_object(objects.make_object(name).mesh, seed=5, points=InHandConfig().depth_points, per_pose_iou=False)


def test_object_outside_frustum_is_empty() -> None:
    mesh = PRIMITIVES["sphere"]()
    r = DepthRenderer(
        num_worlds=3, samples=[sample_surface_points(mesh, 512)], occluders=OccluderSet.empty(),
        config=DepthRendererConfig(camera=CameraConfig(pos_std=0.0, rot_std=0.0)),
    )  # fmt: skip
    # behind the camera, far to the side, and in view (control)
    pos = torch.tensor([[0.3, 0.35, 0.95], [2.0, -2.0, 0.65], [0.0, 0.0, 0.65]])
    quat = torch.tensor([[1.0, 0.0, 0.0, 0.0]] * 3)
    depth = r.render(None, None, pos, quat, torch.zeros(3, dtype=torch.int32))
    assert depth[0].abs().sum() == 0 and depth[1].abs().sum() == 0
    assert (depth[2] > 0).sum() > 20


def test_planar_depth_of_a_facing_box() -> None:
    """A box face squarely facing an axis-aligned camera reads its exact planar depth."""
    mesh = PRIMITIVES["box"]()
    cam = CameraConfig(position=(0.0, 0.0, 1.0), lookat=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0),
                       hfov_deg=(60.0, 60.0), pos_std=0.0, rot_std=0.0)  # fmt: skip
    r = DepthRenderer(num_worlds=1, samples=[sample_surface_points(mesh, 1000)],
                      occluders=OccluderSet.empty(), config=DepthRendererConfig(camera=cam))  # fmt: skip
    depth = r.render(None, None, torch.tensor([[0.0, 0.0, 0.7]]), torch.tensor([[1.0, 0, 0, 0]]),
                     torch.zeros(1, dtype=torch.int32))[0, 0]  # fmt: skip
    vals = depth[depth > 0]
    np.testing.assert_allclose(vals.numpy(), 0.3 - 0.025, atol=2e-5)
    # its silhouette: a 5 cm face at 0.275 m spans 0.05 fx / 0.275 pixels (fx from the 60° FOV)
    side = 0.05 * (0.5 * cam.width / np.tan(np.radians(30.0))) / 0.275  # 10.08 px
    rows, cols = torch.nonzero(depth > 0, as_tuple=True)
    for idx in (rows, cols):
        assert abs(int(idx.max() - idx.min()) + 1 - side) <= 1.0
    assert abs(vals.numel() - side**2) <= 2 * side + 1
