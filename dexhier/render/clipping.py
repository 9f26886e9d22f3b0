"""Clip lines that stop surfels from spilling over a mesh's convex sharp edges.

A surfel near the edge of a box face is a disk that would stick out past the edge, growing the
silhouette there by up to its radius. Each sample gets up to two clip lines in its tangent
plane, (m, delta) with unit m: the disk keeps only points q (relative to the sample) with
q . m <= delta, i.e. the side of the nearby sharp edge its face is on. Only convex edges clip:
past a concave edge a disk runs into the solid, where the faces beyond the edge hide it.

Clipping removes coverage the covering radius assumed; ``cover.py`` gives it back.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["NO_CLIP", "SHARP_DEG", "convex_sharp_edges", "edge_points", "face_patches", "sharp_edge_clips"]

NO_CLIP = np.array([0.0, 0.0, 0.0, 1.0e6], dtype=np.float32)  # m = 0: never clips
SHARP_DEG = 25.0  # dihedral angle above which an edge counts as sharp


def convex_sharp_edges(mesh: trimesh.Trimesh, angle_deg: float = SHARP_DEG) -> np.ndarray:
    """Indices into ``mesh.face_adjacency`` of the convex edges sharper than ``angle_deg``."""
    angles = np.asarray(mesh.face_adjacency_angles)
    sharp = (angles > np.radians(angle_deg)) & np.asarray(mesh.face_adjacency_convex, dtype=bool)
    return np.nonzero(sharp)[0]


def sharp_edge_clips(
    mesh: trimesh.Trimesh,
    points: np.ndarray,
    normals: np.ndarray,
    radius: float | np.ndarray,
    *,
    angle_deg: float = SHARP_DEG,
) -> np.ndarray:
    """Clip lines float32 [P, 2, 4] (m.xyz, delta) for samples within ``radius`` of convex sharp
    edges.

    Args:
        mesh: the sampled mesh.
        points, normals: [P, 3] samples.
        radius: the largest surfel radius the renderer may use (edges farther away are ignored),
            one for all samples or one per sample [P].
        angle_deg: dihedral angle above which an edge counts as sharp.
    """
    p = points.shape[0]
    clips = np.tile(NO_CLIP, (p, 2, 1))
    edges = np.asarray(mesh.face_adjacency_edges)[convex_sharp_edges(mesh, angle_deg)]
    if edges.shape[0] == 0:
        return clips
    seg = np.asarray(mesh.vertices, np.float64)[edges]
    a, b = seg[:, 0], seg[:, 1]  # [E, 3]
    ab = b - a
    ab_len2 = np.maximum((ab * ab).sum(-1), 1e-18)
    pts = points.astype(np.float64)
    nrm = normals.astype(np.float64)
    reach = np.broadcast_to(np.asarray(radius, np.float64), (p,))
    for i in range(p):
        t = np.clip(((pts[i] - a) * ab).sum(-1) / ab_len2, 0.0, 1.0)
        closest = a + t[:, None] * ab
        off = closest - pts[i]
        # direction to the edge within the tangent plane, and how far off-plane the edge is
        normal_part = off @ nrm[i]
        tang = off - normal_part[:, None] * nrm[i]
        dist = np.linalg.norm(tang, axis=1)
        near = (np.linalg.norm(off, axis=1) < reach[i]) & (np.abs(normal_part) < 0.25 * reach[i])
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


def face_patches(mesh: trimesh.Trimesh, angle_deg: float = SHARP_DEG) -> np.ndarray:
    """Patch label int64 [F] per face: faces connected without crossing a convex sharp edge."""
    adj = np.asarray(mesh.face_adjacency)
    smooth = np.ones(len(adj), dtype=bool)
    smooth[convex_sharp_edges(mesh, angle_deg)] = False
    a, b = adj[smooth, 0], adj[smooth, 1]
    f = len(mesh.faces)
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(f, f))
    return connected_components(graph, directed=False)[1].astype(np.int64)


def edge_points(mesh: trimesh.Trimesh, step: float, *, angle_deg: float = SHARP_DEG) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` along each convex sharp edge, just inside both faces beside it (a
    hundredth of ``step`` in): (points float64 [K, 3], faces int64 [K]).

    Where a disk is clipped its coverage is thinnest on the clip line, so these are the points
    the cover must reach; area-uniform points come arbitrarily close to an edge only in the limit.
    """
    sharp = convex_sharp_edges(mesh, angle_deg)
    if sharp.size == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    verts = np.asarray(mesh.vertices, np.float64)
    edges = np.asarray(mesh.face_adjacency_edges)[sharp]
    faces = np.asarray(mesh.face_adjacency)[sharp]
    centroids = np.asarray(mesh.triangles_center, np.float64)
    out_p, out_f = [], []
    for (va, vb), pair in zip(edges, faces, strict=True):
        a, b = verts[va], verts[vb]
        k = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1) + 1
        along = a + np.linspace(0.0, 1.0, k)[:, None] * (b - a)
        for f in pair:
            to_c = centroids[f] - along  # towards the centroid stays inside the triangle
            lam = np.minimum(0.01 * step / np.maximum(np.linalg.norm(to_c, axis=1), 1e-18), 0.5)
            out_p.append(along + lam[:, None] * to_c)
            out_f.append(np.full(k, f, dtype=np.int64))
    return np.concatenate(out_p), np.concatenate(out_f)
