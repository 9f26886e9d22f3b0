"""Ground truth by ray casting with classic MuJoCo, and the metrics that compare depth images."""

from __future__ import annotations

from collections.abc import Collection

import mujoco
import numpy as np
from scipy import ndimage

__all__ = ["depth_metrics", "raycast_depth", "silhouette_interior"]


def raycast_depth(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    *,
    cam_pos: np.ndarray,
    cam_rot: np.ndarray,
    intrinsics: np.ndarray,
    height: int,
    width: int,
    object_geoms: Collection[int],
) -> np.ndarray:
    """Segmented planar depth [H, W] float32 by one ``mj_multiRay`` ray per pixel centre.

    A pixel gets the planar depth of the nearest surface if that surface is one of
    ``object_geoms``, else 0 (background, or another geom in front). ``data`` must hold
    up-to-date kinematics (``mj_kinematics`` or ``mj_forward``).

    Args:
        cam_pos: [3] camera position; cam_rot: [3, 3] camera-to-world rotation (x right, y up,
            looking along -z); intrinsics: (fx, fy, cx, cy) in pixels, the renderer's convention.
    """
    fx, fy, cx, cy = (float(v) for v in intrinsics)
    jj, ii = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    d_cam = np.stack(
        [(ii + 0.5 - cx) / fx, -(jj + 0.5 - cy) / fy, -np.ones_like(ii, dtype=np.float64)], -1
    ).reshape(-1, 3)
    norm = np.linalg.norm(d_cam, axis=1)
    d_world = (np.asarray(cam_rot, np.float64) @ (d_cam / norm[:, None]).T).T
    nray = d_world.shape[0]
    geomid = np.zeros(nray, dtype=np.int32)
    dist = np.zeros(nray, dtype=np.float64)
    mujoco.mj_multiRay(
        model, data, np.asarray(cam_pos, np.float64), d_world.reshape(-1).copy(), None, 1, -1,
        geomid, dist, None, nray, 1.0e4,
    )  # fmt: skip
    obj = np.isin(geomid, np.fromiter(object_geoms, dtype=np.int32)) & (dist >= 0.0)
    depth = np.where(obj, dist / norm, 0.0)
    return depth.reshape(height, width).astype(np.float32)


def silhouette_interior(ref: np.ndarray) -> np.ndarray:
    """Pixels strictly inside the object silhouettes of ``ref`` [..., H, W] (0 = not object):
    object pixels whose 8 neighbours are object too (the silhouette eroded by one pixel).

    Why one pixel: a pixel on the outline has its centre within about a pixel of the object's
    edge, where a surfel silhouette may differ from the exact one by a fraction of a pixel (it
    is measured by IoU); a pixel whose whole 3x3 neighbourhood is object has its centre inside
    the outline by at least half a pixel, so a renderer without holes must draw it.
    """
    mask = np.asarray(ref) > 0.0
    structure = np.ones((1,) * (mask.ndim - 2) + (3, 3), dtype=bool)
    return ndimage.binary_erosion(mask, structure=structure)


def depth_metrics(pred: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """Object-mask IoU, median |depth error| (mm) on pixels that both call object, and the
    holes: pixels strictly inside the reference silhouette (:func:`silhouette_interior`) that
    ``pred`` calls background.

    Both images use 0 for "not object" ([H, W] or a batch [..., H, W]). An image pair that is
    empty in both gives IoU 1.
    """
    pred = np.asarray(pred, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    if pred.shape != ref.shape:
        raise ValueError(f"shapes differ: {pred.shape} vs {ref.shape}")
    pm, rm = pred > 0.0, ref > 0.0
    union = int((pm | rm).sum())
    inter = pm & rm
    iou = 1.0 if union == 0 else float(inter.sum()) / union
    err = np.abs(pred[inter] - ref[inter]) * 1e3
    return {
        "iou": iou,
        "median_abs_err_mm": float(np.median(err)) if err.size else 0.0,
        "ref_pixels": int(rm.sum()),
        "pred_pixels": int(pm.sum()),
        "interior_holes": int((silhouette_interior(ref) & ~pm).sum()),
    }
