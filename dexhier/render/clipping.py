"""Clip lines that stop surfels from spilling over a mesh's sharp edges.

A surfel near the edge of a box face is a disk that would stick out past the edge, growing the
silhouette there by up to its radius. Each sample gets up to two clip lines in its tangent
plane, (m, delta) with unit m: the disk keeps only points q (relative to the sample) with
q . m <= delta, i.e. the side of the nearby sharp edge its face is on.
"""

from __future__ import annotations

import numpy as np
import trimesh

__all__ = ["NO_CLIP", "sharp_edge_clips"]

NO_CLIP = np.array([0.0, 0.0, 0.0, 1.0e6], dtype=np.float32)  # m = 0: never clips


def _sharp_edges(mesh: trimesh.Trimesh, angle_deg: float) -> np.ndarray:
    """[E, 2, 3] end points of edges whose dihedral angle exceeds ``angle_deg``."""
    angles = np.asarray(mesh.face_adjacency_angles)
    edges = np.asarray(mesh.face_adjacency_edges)[angles > np.radians(angle_deg)]
    return np.asarray(mesh.vertices, np.float64)[edges]


def sharp_edge_clips(
    mesh: trimesh.Trimesh,
    points: np.ndarray,
    normals: np.ndarray,
    radius: float,
    *,
    angle_deg: float = 25.0,
) -> np.ndarray:
    """Clip lines float32 [P, 2, 4] (m.xyz, delta) for samples within ``radius`` of sharp edges.

    Args:
        mesh: the sampled mesh.
        points, normals: [P, 3] samples.
        radius: the largest surfel radius the renderer may use (edges farther away are ignored).
        angle_deg: dihedral angle above which an edge counts as sharp.
    """
    p = points.shape[0]
    clips = np.tile(NO_CLIP, (p, 2, 1))
    seg = _sharp_edges(mesh, angle_deg)
    if seg.shape[0] == 0:
        return clips
    a, b = seg[:, 0], seg[:, 1]  # [E, 3]
    ab = b - a
    ab_len2 = np.maximum((ab * ab).sum(-1), 1e-18)
    pts = points.astype(np.float64)
    nrm = normals.astype(np.float64)
    for i in range(p):
        t = np.clip(((pts[i] - a) * ab).sum(-1) / ab_len2, 0.0, 1.0)
        closest = a + t[:, None] * ab
        off = closest - pts[i]
        # direction to the edge within the tangent plane, and how far off-plane the edge is
        normal_part = off @ nrm[i]
        tang = off - normal_part[:, None] * nrm[i]
        dist = np.linalg.norm(tang, axis=1)
        near = (np.linalg.norm(off, axis=1) < radius) & (np.abs(normal_part) < 0.25 * radius)
        near &= dist > 1e-9
        if not near.any():
            continue
        idx = np.nonzero(near)[0][np.argsort(dist[near])]
        k = 0
        used: list[np.ndarray] = []
        for e in idx:
            m = tang[e] / dist[e]
            if any(float(m @ u) > 0.9 for u in used):
                continue  # same edge direction as a clip already kept
            clips[i, k, :3] = m
            clips[i, k, 3] = dist[e]
            used.append(m)
            k += 1
            if k == 2:
                break
    return clips
