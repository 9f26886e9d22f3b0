"""Surface samples (points + normals) of object meshes for the splatting renderer.

The renderer draws every sample as a small disk (a *surfel*) in the tangent plane of the
surface. Oriented disks seen edge-on at the silhouette add almost nothing outside it, so the
object's outline is not dilated the way screen-aligned splats would dilate it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from dexhier.render.clipping import NO_CLIP
from dexhier.render.cover import cover_clipped
from dexhier.render.curvature import convex_curvature

__all__ = ["SurfaceSamples", "facing_order", "sample_surface_points", "pack_variants"]


@dataclass(frozen=True)
class SurfaceSamples:
    """Evenly spread samples of one object surface, in the object body frame (metres).

    Args:
        points: float32 [P, 3] sample positions.
        normals: float32 [P, 3] unit outward surface normals at the samples.
        spacing: covering radius of the samples: (approximately) every point of the surface
            lies within ``spacing`` of some sample. The renderer sizes each disk from it.
        clips: float32 [P, 2, 4] clip lines (m.xyz, delta) of each disk at sharp edges (see
            ``clipping.py``); None means no clipping (fine for smooth objects).
        curvature: float32 [P] convex curvature (1/m) the disk is bent to (see
            ``curvature.py``); None means flat disks.
        extra_radius: float32 [P] metres each disk's radius exceeds the renderer's
            ``splat_scale * spacing`` (see ``cover.py``); None means none.

    Example:
        >>> import trimesh
        >>> s = sample_surface_points(trimesh.creation.icosphere(radius=0.03), 512, seed=0)
        >>> s.points.shape, s.normals.shape, 0.0 < s.spacing < 0.01
        ((512, 3), (512, 3), True)
    """

    points: np.ndarray
    normals: np.ndarray
    spacing: float
    clips: np.ndarray | None = None
    curvature: np.ndarray | None = None
    extra_radius: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.extra_radius is not None:
            if self.extra_radius.shape != (self.points.shape[0],):
                raise ValueError(f"extra_radius must be [P], got {self.extra_radius.shape}")
            if not (np.isfinite(self.extra_radius).all() and (self.extra_radius >= 0.0).all()):
                raise ValueError("extra_radius must be finite and >= 0 metres (a disk never shrinks)")
        if self.clips is not None and self.clips.shape != (self.points.shape[0], 2, 4):
            raise ValueError(f"clips must be [P, 2, 4], got {self.clips.shape}")
        if self.curvature is not None and self.curvature.shape != (self.points.shape[0],):
            raise ValueError(f"curvature must be [P], got {self.curvature.shape}")
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            raise ValueError(f"points must be [P, 3], got {self.points.shape}")
        if self.normals.shape != self.points.shape:
            raise ValueError(
                f"normals must match points {self.points.shape}, got {self.normals.shape}"
            )
        if not (np.isfinite(self.spacing) and self.spacing > 0.0):
            raise ValueError(f"spacing must be a positive finite distance, got {self.spacing}")


MAX_SPLAT_SCALE = 2.0  # clip lines are computed for disks up to this multiple of spacing


def sample_surface_points(
    mesh: trimesh.Trimesh,
    n: int,
    *,
    oversample: int = 8,
    seed: int = 0,
    clip_sharp_edges: bool = True,
    bend_to_curvature: bool = True,
) -> SurfaceSamples:
    """Sample ``n`` evenly spread points with normals on a mesh surface.

    Draws ``oversample * n`` area-uniform candidates, then keeps ``n`` of them by greedy
    farthest-point selection, which spreads them evenly and yields the covering radius
    (``spacing``) as the largest distance from a candidate to its nearest kept sample. The
    samples come back in :func:`facing_order` (grouped by normal direction).

    Args:
        mesh: a triangle mesh in the object body frame (metres). Normals come from the faces,
            so the mesh should be consistently wound (watertight meshes from trimesh are).
        n: number of samples to keep (the renderer is designed for 1-2k per object).
        oversample: candidates drawn per kept sample (>= 2).
        seed: seed of the candidate draw; the result is deterministic for a fixed seed.
        clip_sharp_edges: compute clip lines at convex edges sharper than 25 degrees (box
            edges, cylinder rims) so the disks do not spill over them, and the disk growth and
            extra samples that keep the clipped disks covering the surface (``cover.py``; the
            count can then exceed ``n`` by a few percent).
        bend_to_curvature: estimate each sample's convex curvature so its disk is drawn as a
            spherical cap that stays on curved surfaces.

    Returns:
        A :class:`SurfaceSamples` with ``points``/``normals`` float32 [P, 3], P >= n.
    """
    if n < 4:
        raise ValueError(f"n must be >= 4 samples, got {n}")
    if oversample < 2:
        raise ValueError(f"oversample must be >= 2, got {oversample}")
    if len(mesh.faces) == 0:
        raise ValueError("mesh has no faces; pass a triangle mesh with a surface")
    cand, face = trimesh.sample.sample_surface(mesh, n * oversample, seed=seed)
    cand = np.asarray(cand, dtype=np.float64)
    normals = np.asarray(mesh.face_normals, dtype=np.float64)[face]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    dist = np.linalg.norm(cand - cand[0], axis=1)
    for k in range(1, n):
        keep[k] = int(np.argmax(dist))
        np.minimum(dist, np.linalg.norm(cand - cand[keep[k]], axis=1), out=dist)
    spacing = float(dist.max())
    points, normals = cand[keep], normals[keep]
    clips = extra_radius = curvature = None
    if clip_sharp_edges:
        cover = cover_clipped(mesh, points, face[keep], cand, face, spacing, splat_reach=MAX_SPLAT_SCALE,
                              bend_to_curvature=bend_to_curvature)
        points, normals, clips, extra_radius = cover.points, cover.normals, cover.clips, cover.extra_radius
        if bend_to_curvature:
            curvature = cover.curvature
    elif bend_to_curvature:
        curvature = convex_curvature(points, normals, spacing)
    order = facing_order(normals)
    points = np.asarray(points, np.float32)[order]
    normals = np.asarray(normals, np.float32)[order]
    if clips is not None:
        clips, extra_radius = clips[order], extra_radius[order]
    if curvature is not None:
        curvature = np.asarray(curvature, np.float32)[order]
    return SurfaceSamples(
        points=points, normals=normals, spacing=spacing, clips=clips, curvature=curvature,
        extra_radius=extra_radius,
    )


def facing_order(normals: np.ndarray) -> np.ndarray:
    """Permutation that sorts samples along a Morton curve over their normal directions.

    Why: the splat kernel runs one GPU thread per sample and drops back-facing ones at once.
    Farthest-point selection leaves neighbouring samples on opposite sides of the object, so
    every 32-thread warp mixed front and back faces and none could retire early; sorted by
    normal, whole warps face away together (and front-facing neighbours write neighbouring
    pixels). The order does not change the image (the z-buffer takes an atomic minimum).
    """
    q = np.clip(((np.asarray(normals, dtype=np.float64) + 1.0) * 511.5).astype(np.int64), 0, 1023)
    code = np.zeros(len(q), dtype=np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
    return np.argsort(code, kind="stable")


def pack_variants(
    samples: list[SurfaceSamples],
) -> tuple[np.ndarray, ...]:
    """Pad per-variant samples to a common count for the renderer.

    Args:
        samples: one :class:`SurfaceSamples` per object variant (V of them).

    Returns:
        ``points`` float32 [V, P, 3], ``normals`` float32 [V, P, 3], ``counts`` int32 [V]
        (valid samples per variant, the rest is zero padding), ``spacing`` float32 [V] and
        ``clips`` float32 [V, P, 2, 4] (no-clip rows where a variant has none),
        ``curvature`` float32 [V, P] (0 = flat) and ``extra_radius`` float32 [V, P] (0 where a
        variant has none), with P the largest count.
    """
    if len(samples) == 0:
        raise ValueError("need at least one object variant")
    p_max = max(s.points.shape[0] for s in samples)
    v = len(samples)
    points = np.zeros((v, p_max, 3), dtype=np.float32)
    normals = np.zeros((v, p_max, 3), dtype=np.float32)
    counts = np.zeros(v, dtype=np.int32)
    spacing = np.zeros(v, dtype=np.float32)
    clips = np.tile(NO_CLIP, (v, p_max, 2, 1))
    curvature = np.zeros((v, p_max), dtype=np.float32)
    extra_radius = np.zeros((v, p_max), dtype=np.float32)
    for i, s in enumerate(samples):
        c = s.points.shape[0]
        points[i, :c] = s.points
        normals[i, :c] = s.normals
        counts[i] = c
        spacing[i] = s.spacing
        if s.clips is not None:
            clips[i, :c] = s.clips
        if s.curvature is not None:
            curvature[i, :c] = s.curvature
        if s.extra_radius is not None:
            extra_radius[i, :c] = s.extra_radius
    return points, normals, counts, spacing, clips, curvature, extra_radius
