"""Surface samples (points + normals) of object meshes for the splatting renderer.

The renderer draws every sample as a small disk (a *surfel*) in the tangent plane of the
surface. Oriented disks seen edge-on at the silhouette add almost nothing outside it, so the
object's outline is not dilated the way screen-aligned splats would dilate it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

__all__ = ["SurfaceSamples", "sample_surface_points", "pack_variants"]


@dataclass(frozen=True)
class SurfaceSamples:
    """Evenly spread samples of one object surface, in the object body frame (metres).

    Args:
        points: float32 [P, 3] sample positions.
        normals: float32 [P, 3] unit outward surface normals at the samples.
        spacing: covering radius of the samples: (approximately) every point of the surface
            lies within ``spacing`` of some sample. The renderer sizes each disk from it.

    Example:
        >>> import trimesh
        >>> s = sample_surface_points(trimesh.creation.icosphere(radius=0.03), 512, seed=0)
        >>> s.points.shape, s.normals.shape, 0.0 < s.spacing < 0.01
        ((512, 3), (512, 3), True)
    """

    points: np.ndarray
    normals: np.ndarray
    spacing: float

    def __post_init__(self) -> None:
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            raise ValueError(f"points must be [P, 3], got {self.points.shape}")
        if self.normals.shape != self.points.shape:
            raise ValueError(
                f"normals must match points {self.points.shape}, got {self.normals.shape}"
            )
        if not (np.isfinite(self.spacing) and self.spacing > 0.0):
            raise ValueError(f"spacing must be a positive finite distance, got {self.spacing}")


def sample_surface_points(
    mesh: trimesh.Trimesh, n: int, *, oversample: int = 8, seed: int = 0
) -> SurfaceSamples:
    """Sample ``n`` evenly spread points with normals on a mesh surface.

    Draws ``oversample * n`` area-uniform candidates, then keeps ``n`` of them by greedy
    farthest-point selection, which spreads them evenly and yields the covering radius
    (``spacing``) as the largest distance from a candidate to its nearest kept sample.

    Args:
        mesh: a triangle mesh in the object body frame (metres). Normals come from the faces,
            so the mesh should be consistently wound (watertight meshes from trimesh are).
        n: number of samples to keep (the renderer is designed for 1-2k per object).
        oversample: candidates drawn per kept sample (>= 2).
        seed: seed of the candidate draw; the result is deterministic for a fixed seed.

    Returns:
        A :class:`SurfaceSamples` with ``points``/``normals`` float32 [n, 3].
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
    return SurfaceSamples(
        points=cand[keep].astype(np.float32),
        normals=normals[keep].astype(np.float32),
        spacing=spacing,
    )


def pack_variants(
    samples: list[SurfaceSamples],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pad per-variant samples to a common count for the renderer.

    Args:
        samples: one :class:`SurfaceSamples` per object variant (V of them).

    Returns:
        ``points`` float32 [V, P, 3], ``normals`` float32 [V, P, 3], ``counts`` int32 [V]
        (valid samples per variant, the rest is zero padding) and ``spacing`` float32 [V],
        with P the largest count.
    """
    if len(samples) == 0:
        raise ValueError("need at least one object variant")
    p_max = max(s.points.shape[0] for s in samples)
    v = len(samples)
    points = np.zeros((v, p_max, 3), dtype=np.float32)
    normals = np.zeros((v, p_max, 3), dtype=np.float32)
    counts = np.zeros(v, dtype=np.int32)
    spacing = np.zeros(v, dtype=np.float32)
    for i, s in enumerate(samples):
        c = s.points.shape[0]
        points[i, :c] = s.points
        normals[i, :c] = s.normals
        counts[i] = c
        spacing[i] = s.spacing
    return points, normals, counts, spacing
