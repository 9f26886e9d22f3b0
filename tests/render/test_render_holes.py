"""No holes: every object variant at random poses draws every pixel strictly inside its
silhouette (the ray-cast silhouette eroded by one pixel, ``silhouette_interior``)."""

from __future__ import annotations

import numpy as np
import torch
from helpers.scenes import object_scene, random_states, reference_depth, scene_batch

from dexhier.envs.config import HORA_DEPTH_CAMERA, InHandConfig
from dexhier.envs.objects import ALL_OBJECTS, make_object
from dexhier.render import (
    DepthRenderer,
    DepthRendererConfig,
    OccluderSet,
    depth_metrics,
    sample_surface_points,
)

POSES = 6


def test_no_background_inside_any_silhouette() -> None:
    cam = HORA_DEPTH_CAMERA  # the envs' camera (64x64, randomized FOV and pose noise)
    holes, interior = {}, 0
    for k, (name, scale) in enumerate((n, s) for n in ALL_OBJECTS for s in make_object(n).scales):
        mesh = make_object(name).scaled(scale)[0]
        scene = object_scene(mesh, camera=cam)
        samples = sample_surface_points(mesh, InHandConfig().depth_points, seed=k)  # as the env samples
        r = DepthRenderer(num_worlds=POSES, samples=[samples], occluders=OccluderSet.empty(),
                          config=DepthRendererConfig(camera=cam), generator=torch.Generator().manual_seed(k))
        qpos = random_states(scene, POSES, seed=k)
        b = scene_batch(scene, qpos)
        depth = r.render(None, None, b.obj_pos, b.obj_quat, torch.zeros(POSES, dtype=torch.int32)).numpy()[:, 0]
        ref = reference_depth(scene, qpos, r.camera)
        m = depth_metrics(depth, ref)
        assert m["iou"] >= 0.97, (name, scale, m)
        interior += int((ref > 0).sum())
        if m["interior_holes"]:
            holes[f"{name} x{scale}"] = m["interior_holes"]
    assert interior > 20_000, "the objects should fill a good part of the images"
    assert not holes, f"background pixels strictly inside the silhouette: {holes}"


def test_interior_holes_are_counted() -> None:
    """The metric itself: a pinhole inside a square counts, background on the outline does not."""
    ref = np.zeros((2, 12, 12), np.float32)
    ref[:, 2:10, 2:10] = 0.3
    pred = ref.copy()
    pred[0, 5, 6] = 0.0  # inside
    pred[1, 2, 4] = 0.0  # on the outline
    assert depth_metrics(pred[0], ref[0])["interior_holes"] == 1
    assert depth_metrics(pred[1], ref[1])["interior_holes"] == 0
    assert depth_metrics(pred, ref)["interior_holes"] == 1
