"""Surfels that still cover the surface where clip lines cut them.

Clipping a disk at a sharp edge removes coverage the covering radius assumed: a point next to
an edge may be nearest to a sample across it, whose disk stops at the edge, and a disk bent to
its curvature meets a pixel ray a little off the point the ray aims at, which near a clip line
can fall beyond it. So the cover is checked at set-up with the renderer's own ray-surfel test:
rays from several directions (up to ``MAX_TILT_DEG`` off the normal) at every surface point
near a clipped sample, and at points along the sharp edges. Where no surfel takes a ray, the
sample of the point's patch (faces joined without crossing a convex sharp edge) that needs the
least change grows its disk by what the ray needs (``extra_radius``, added to the renderer's
radius) and moves its clip lines out to the hit, by at most ``MAX_SHIFT`` spacings (a dent's
rim seen from outside curves away from a straight line through it); a point that no such sample
reaches within ``MAX_EXTRA`` spacings of growth becomes a sample itself. All of it happens once per variant, so the
renderer's per-pixel work stays that of the clipped disks (a few grown ones, a few more samples).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from dexhier.render.clipping import edge_points, face_patches, sharp_edge_clips
from dexhier.render.curvature import convex_curvature
from dexhier.render.kernels import MAX_CAP_RADIUS

__all__ = ["Cover", "cover_clipped"]

MAX_TILT_DEG = 60.0  # the steepest view of a surface point that is checked
MAX_EXTRA = 1.0  # a disk grows by at most this many spacings; beyond, a sample is added
CLIP_MARGIN = 0.02  # spacings a moved clip line passes its farthest hit by
MAX_SHIFT = 0.1  # spacings a clip line may move out (the most a disk may spill past its edge)
NEIGHBOURS = 8  # samples tested per ray


@dataclass(frozen=True)
class Cover:
    """Samples, clip lines and disk growth with which the clipped surfels cover a mesh.

    Args:
        points, normals: float32 [P', 3], the input samples first, then any added ones.
        clips: float32 [P', 2, 4] clip lines (m.xyz, delta).
        curvature: float32 [P'] convex curvature (1/m) of each disk (see ``curvature.py``).
        extra_radius: float32 [P'] >= 0 metres each disk's radius exceeds the renderer's
            ``splat_scale * spacing``.
    """

    points: np.ndarray
    normals: np.ndarray
    clips: np.ndarray
    curvature: np.ndarray
    extra_radius: np.ndarray


def _view_dirs(normals: np.ndarray) -> np.ndarray:
    """[C, V, 3] unit directions towards a camera: the normal and 4 azimuths at each of two tilts."""
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(n, u)
    dirs = [n]
    for tilt in (0.5 * MAX_TILT_DEG, MAX_TILT_DEG):
        ct, st = np.cos(np.radians(tilt)), np.sin(np.radians(tilt))
        for az in np.radians(np.arange(4) * 90.0 + (45.0 if tilt == MAX_TILT_DEG else 0.0)):
            dirs.append(ct * n + st * (np.cos(az) * u + np.sin(az) * w))
    return np.stack(dirs, axis=1)


def _ray_hits(target, view, pts, nrm, curv, radius, clips, idx):
    """Where rays towards ``target`` [R, 3] from far along ``view`` [R, 3] meet the surfels
    ``idx`` [R, K], as the renderer's splat tests them (front-facing, cap or plane): ``t``
    [R, K] (distance before the target, -inf for a miss), the hit offset ``q`` [R, K, 3] from
    each surfel's centre, and whether the radius and clip lines keep it."""
    o = target + view  # ray origin, a metre out; direction d = -view; the target is at t = 1
    d = -view
    p, n, k = pts[idx], nrm[idx], curv[idx]
    rel = p - o[:, None, :]
    n_rel = np.einsum("rki,rki->rk", n, rel)
    cap = k * MAX_CAP_RADIUS > 1.0
    rad = np.where(cap, 1.0 / np.maximum(k, 1e-12), 0.0)
    b = np.einsum("rki,ri->rk", rel, d) - rad * np.einsum("rki,ri->rk", n, d)  # (s - o) . d
    rel2 = np.einsum("rki,rki->rk", rel, rel)
    disc = b * b - (rel2 - 2.0 * rad * n_rel)  # |s - o|^2 - rad^2 = |rel|^2 - 2 rad n.rel
    den = np.einsum("rki,ri->rk", n, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_cap = np.where(disc >= 0.0, b - np.sqrt(np.maximum(disc, 0.0)), np.inf)
        t_plane = np.where(den < 0.0, n_rel / den, np.inf)
    t = np.where(n_rel < 0.0, np.where(cap, t_cap, t_plane), np.inf)
    hit = np.isfinite(t)
    t = np.where(hit, t, 0.0)
    q = t[..., None] * d[:, None, :] - rel
    c = clips[idx]
    kept = hit & (np.einsum("rki,rki->rk", q, q) <= radius[idx] ** 2)
    kept &= np.einsum("rki,rki->rk", q, c[..., 0, :3]) <= c[..., 0, 3]
    kept &= np.einsum("rki,rki->rk", q, c[..., 1, :3]) <= c[..., 1, 3]
    return np.where(hit, 1.0 - t, -np.inf), q, kept


def cover_clipped(
    mesh: trimesh.Trimesh,
    points: np.ndarray,
    faces: np.ndarray,
    surface: np.ndarray,
    surface_faces: np.ndarray,
    spacing: float,
    *,
    splat_reach: float,
    bend_to_curvature: bool = True,
) -> Cover:
    """Clip lines, curvature, disk growth and extra samples with which clipped disks cover ``mesh``.

    Args:
        mesh: the sampled mesh.
        points, faces: the samples [P, 3] and the faces they lie on [P].
        surface, surface_faces: dense points of the surface [C, 3] and their faces [C] (the
            sampler's candidates); with points along the sharp edges, the points checked.
        spacing: the samples' covering radius; the check draws disks of this radius (plus their
            growth), the smallest the renderer promises no holes at (``splat_scale = 1``).
        splat_reach: the largest multiple of the spacing the renderer may draw a disk at
            (``MAX_SPLAT_SCALE``): clip lines are found for disks that large plus their growth.
        bend_to_curvature: whether the renderer bends disks to the samples' curvature.
    """
    face_n = np.asarray(mesh.face_normals, np.float64)
    labels = face_patches(mesh)
    edge_p, edge_f = edge_points(mesh, spacing / 8.0)
    cand = np.concatenate([np.asarray(surface, np.float64), edge_p])
    cand_f = np.concatenate([np.asarray(surface_faces, np.int64), edge_f])
    pts = np.asarray(points, np.float64)
    fcs = np.asarray(faces, np.int64)
    reach = spacing + MAX_EXTRA * spacing  # the largest disk radius the check may grow to
    clip_reach = splat_reach * spacing + MAX_EXTRA * spacing
    clips = sharp_edge_clips(mesh, pts, face_n[fcs], clip_reach).astype(np.float64)
    clipped = (np.abs(clips[:, :, :3]).sum(-1) > 0.0).any(-1)
    if not clipped.any():
        curv = convex_curvature(pts, face_n[fcs], spacing) if bend_to_curvature else np.zeros(len(pts))
        return Cover(points=pts.astype(np.float32), normals=face_n[fcs].astype(np.float32),
                     clips=clips.astype(np.float32), curvature=np.asarray(curv, np.float32),
                     extra_radius=np.zeros(len(pts), np.float32))
    # only points a clipped disk may reach need the check: elsewhere the spacing covers them
    check = cKDTree(pts[clipped]).query(cand, k=1)[0] <= reach
    while True:
        nrm = face_n[fcs]
        num = len(pts)
        curv = convex_curvature(pts, nrm, spacing).astype(np.float64) if bend_to_curvature else np.zeros(num)
        need_r = np.full(num, spacing)  # the radius (at splat_scale 1) each disk must have
        lines = clips.copy()  # where each clip line must lie
        checked = np.nonzero(check)[0]
        tree = cKDTree(pts)
        views = _view_dirs(face_n[cand_f[checked]])  # [C', V, 3]
        nv = views.shape[1]
        ray_c = np.repeat(checked, nv)  # the candidate each ray aims at
        tgt, view = cand[ray_c], views.reshape(-1, 3)
        nb = tree.query(tgt, k=min(NEIGHBOURS, num))[1].reshape(len(tgt), -1)
        t, q, kept = _ray_hits(tgt, view, pts, nrm, curv, need_r, lines, nb)
        # a surfel that takes the ray at or in front of the point (within half a spacing behind)
        miss = np.nonzero(~(kept & (t >= -0.5 * spacing)).any(-1))[0]
        if miss.size == 0:
            break
        nbm, qm, tm = nb[miss], q[miss], t[miss]
        dist = np.sqrt((qm * qm).sum(-1))
        shift = np.zeros(dist.shape)
        for slot in range(2):
            shift += np.maximum((qm * lines[nbm, slot, :3]).sum(-1) - lines[nbm, slot, 3], 0.0)
        # owners: samples of the point's patch that take the ray near it, within the growth limits
        own = labels[fcs[nbm]] == labels[cand_f[ray_c[miss]]][:, None]
        own &= (np.abs(tm) <= 0.5 * spacing) & (dist <= reach) & (shift <= MAX_SHIFT * spacing)
        cost = np.where(own, np.maximum(dist - need_r[nbm], 0.0) + shift, np.inf)
        first = np.argmin(cost, axis=1)
        rows = np.arange(len(miss))
        ok = own[rows, first]
        owner, qo = nbm[rows, first][ok], qm[rows, first][ok]
        if ok.all():
            # the cheapest owner grows to the hit and moves its clip lines past it
            np.maximum.at(need_r, owner, np.sqrt((qo * qo).sum(-1)))
            for slot in range(2):
                hit = (qo * clips[owner, slot, :3]).sum(-1)
                moved = hit > clips[owner, slot, 3]
                np.maximum.at(lines[:, slot, 3], owner[moved], hit[moved] + CLIP_MARGIN * spacing)
            break
        # no sample of the patch reaches: the missed points become samples, a spacing apart
        chosen: list[int] = []
        for c in np.unique(ray_c[miss[~ok]]):
            if not chosen or np.linalg.norm(cand[chosen] - cand[c], axis=1).min() > spacing:
                chosen.append(int(c))
        new_clips = sharp_edge_clips(mesh, cand[chosen], face_n[cand_f[chosen]], clip_reach).astype(np.float64)
        pts = np.concatenate([pts, cand[chosen]])
        fcs = np.concatenate([fcs, cand_f[chosen]])
        clips = np.concatenate([clips, new_clips])
        if (np.abs(new_clips[:, :, :3]).sum(-1) > 0.0).any():
            check |= cKDTree(cand[chosen]).query(cand, k=1)[0] <= reach
    return Cover(points=pts.astype(np.float32), normals=face_n[fcs].astype(np.float32),
                 clips=lines.astype(np.float32), curvature=curv.astype(np.float32),
                 extra_radius=(need_r - spacing).astype(np.float32))
