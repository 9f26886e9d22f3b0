"""Warp kernels of the pseudo-z-buffer depth renderer.

One frame is four launches, all on preallocated arrays (CUDA-graph capturable):

1. ``world_prep`` (N threads): object pose in the camera frame, variant index as int32 (or
   ``SKIPPED`` for a world left out of this frame, whose image stays as it was), and the
   coefficients of the pixel rays (so setting up a pixel's ray takes no division).
2. ``occluder_prep`` (N x G threads): each hand primitive in the camera frame, the ray origin in
   its local frame, its screen rectangle and its nearest depth.
3. ``splat_objects`` (N x P threads): every front-facing object surfel is intersected with the
   pixel rays in its screen rectangle (the part its clip lines keep, so a disk cut at an edge
   tests only the pixels it can reach); hits go into an int32 z-buffer by ``atomic_min`` of the
   depth quantised to ``quantum`` metres. Each surfel has its own radius.
4. ``resolve`` (N x H*W threads): reads the z-buffer, restores it to empty (so no separate clear
   pass is needed after the one at construction), and writes the object's depth unless one of
   the hand primitives is hit first along the pixel ray, else 0.

Hand occlusion is analytic (ray-primitive per pixel) and done *only at object pixels* in the
resolve: the hand does not need to be drawn at all, only tested where it can hide the object.
That is exact (no sampling holes or dilation) and cheaper than splatting hand samples, which
would need many thousands of samples per world to cover a palm and 16 links without holes,
plus an atomic per covered pixel; here the cost is (object pixels) x (primitives whose screen
rectangle contains the pixel and that start in front of the object), a few per pixel.
"""

from __future__ import annotations

from typing import Any

import warp as wp

from dexhier.render.geometry import (
    NO_HIT,
    box_pixel_rect,
    camera_half_extents,
    clipped_cap_pixel_rect,
    pixel_ray,
    quat_wxyz_to_mat,
    ray_coefficients,
    ray_primitive,
)

ZBUF_EMPTY = 2147483647  # int32 max: no surface at this pixel
INVALID = -1  # variant index out of range: the world draws nothing (an empty image)
SKIPPED = -2  # world not drawn in this frame: its image is left as it was
MAX_CAP_RADIUS = 0.25  # flatter surfels are drawn as planar disks (float32 precision)


@wp.kernel(enable_backward=False)
def world_prep(
    cam_pos: wp.array[wp.vec3],
    cam_rot: wp.array[wp.mat33],
    obj_pos: wp.array[wp.vec3],
    obj_quat: wp.array[wp.vec4],
    variant: wp.array[Any],
    num_variants: int,
    intrinsics: wp.array[wp.vec4],
    drawn: wp.array[wp.int32],
    # out
    obj_rot_cam: wp.array[wp.mat33],
    obj_pos_cam: wp.array[wp.vec3],
    variant_out: wp.array[wp.int32],
    ray_coef: wp.array[wp.vec4],
):
    w = wp.tid()
    if drawn[w] == 0:
        variant_out[w] = SKIPPED
        return
    ray_coef[w] = ray_coefficients(intrinsics[w])
    rc_t = wp.transpose(cam_rot[w])
    obj_rot_cam[w] = rc_t @ quat_wxyz_to_mat(obj_quat[w])
    obj_pos_cam[w] = rc_t @ (obj_pos[w] - cam_pos[w])
    v = int(variant[w])
    if v < 0 or v >= num_variants:
        v = INVALID  # checked on the host in debug mode (DepthRenderer.invalid_variants)
    variant_out[w] = wp.int32(v)


@wp.kernel(enable_backward=False)
def occluder_prep(
    geom_xpos: wp.array2d[wp.vec3],
    geom_xmat: wp.array2d[wp.mat33],
    occ_geom: wp.array[wp.int32],
    occ_prim: wp.array[wp.int32],
    occ_size: wp.array[wp.vec3],
    cam_pos: wp.array[wp.vec3],
    cam_rot: wp.array[wp.mat33],
    intrinsics: wp.array[wp.vec4],
    width: int,
    height: int,
    # out
    occ_rot: wp.array2d[wp.mat33],
    occ_origin: wp.array2d[wp.vec3],
    occ_rect: wp.array2d[wp.vec4i],
    occ_zmin: wp.array2d[float],
):
    w, g = wp.tid()
    gid = occ_geom[g]
    xmat_t = wp.transpose(geom_xmat[w, gid])
    rc = cam_rot[w]
    # local-from-camera rotation and the camera origin in the geom's local frame
    local_from_cam = xmat_t @ rc
    occ_rot[w, g] = local_from_cam
    occ_origin[w, g] = xmat_t @ (cam_pos[w] - geom_xpos[w, gid])
    center = wp.transpose(rc) @ (geom_xpos[w, gid] - cam_pos[w])
    # the primitive's camera-frame bounding box: tighter than its bounding sphere for links
    ext = camera_half_extents(occ_prim[g], occ_size[g], wp.transpose(local_from_cam))
    occ_rect[w, g] = box_pixel_rect(center, ext, intrinsics[w], width, height)
    occ_zmin[w, g] = -center[2] - ext[2]


@wp.kernel(enable_backward=False)
def splat_objects(
    points: wp.array2d[wp.vec3],
    normals: wp.array2d[wp.vec3],
    clip0: wp.array2d[wp.vec4],
    clip1: wp.array2d[wp.vec4],
    curvature: wp.array2d[float],
    counts: wp.array[wp.int32],
    radius: wp.array2d[float],
    variant: wp.array[wp.int32],
    obj_rot_cam: wp.array[wp.mat33],
    obj_pos_cam: wp.array[wp.vec3],
    intrinsics: wp.array[wp.vec4],
    ray_coef: wp.array[wp.vec4],
    width: int,
    height: int,
    znear: float,
    zfar: float,
    inv_quantum: float,
    # in/out
    zbuf: wp.array2d[wp.int32],
):
    w, p = wp.tid()
    v = variant[w]
    if v < 0:
        return
    if p >= counts[v]:
        return
    rot = obj_rot_cam[w]
    c = rot @ points[v, p] + obj_pos_cam[w]
    n = rot @ normals[v, p]
    ndc = wp.dot(n, c)
    if ndc >= 0.0:
        return  # back-facing surfel (the camera sits at the origin)
    r = radius[v, p]
    if -c[2] - r <= znear:
        return
    c0 = clip0[v, p]
    c1 = clip1[v, p]
    m0 = rot @ wp.vec3(c0[0], c0[1], c0[2])
    m1 = rot @ wp.vec3(c1[0], c1[1], c1[2])
    intr = intrinsics[w]
    rc = ray_coef[w]
    r2 = r * r
    # bent surfel: a cap of the sphere (centre s, radius rad) tangent at c, when curved enough
    rad = 0.0
    sag = 0.0  # how far the cap bends back from the tangent plane within radius r
    k = curvature[v, p]
    if k * MAX_CAP_RADIUS > 1.0:
        rad = 1.0 / k
        sag = rad - wp.sqrt(wp.max(rad * rad - r2, 0.0))
        if r > rad:
            sag = r  # a cap wider than its sphere: the points stay within r of c anyway
    rect = clipped_cap_pixel_rect(c, n, r, sag, wp.vec4(m0[0], m0[1], m0[2], c0[3]),
                                  wp.vec4(m1[0], m1[1], m1[2], c1[3]), intr, width, height)
    s = c - rad * n
    ss = wp.dot(s, s) - rad * rad
    for j in range(rect[1], rect[3] + 1):
        for i in range(rect[0], rect[2] + 1):
            d = pixel_ray(i, j, rc)
            den = wp.dot(n, d)
            t = float(NO_HIT)
            if rad > 0.0:
                a = wp.dot(d, d)
                b = wp.dot(s, d)
                disc = b * b - a * ss
                if disc >= 0.0:
                    t = (b - wp.sqrt(disc)) / a
            elif den < 0.0:
                t = ndc / den
            if t <= zfar:  # the far clip (< NO_HIT); beyond it the int32 key could overflow
                q = t * d - c
                if wp.dot(q, q) <= r2 and wp.dot(q, m0) <= c0[3] and wp.dot(q, m1) <= c1[3]:
                    key = wp.int32(t * inv_quantum)
                    pix = j * width + i
                    # a plain load first skips the atomic where a nearer surfel already won;
                    # exact, since stored keys only decrease (a stale load is never too small)
                    if key < zbuf[w, pix]:
                        wp.atomic_min(zbuf, w, pix, key)


@wp.kernel(enable_backward=False)
def resolve(
    occ_prim: wp.array[wp.int32],
    occ_size: wp.array[wp.vec3],
    occ_rot: wp.array2d[wp.mat33],
    occ_origin: wp.array2d[wp.vec3],
    occ_rect: wp.array2d[wp.vec4i],
    occ_zmin: wp.array2d[float],
    ray_coef: wp.array[wp.vec4],
    variant: wp.array[wp.int32],
    width: int,
    quantum: float,
    # in/out
    zbuf: wp.array2d[wp.int32],
    depth: wp.array2d[float],
):
    w, pix = wp.tid()
    if variant[w] == SKIPPED:
        return  # its z-buffer is empty (the splat skipped it) and its image stays
    key = zbuf[w, pix]
    if key == ZBUF_EMPTY:
        depth[w, pix] = 0.0
        return
    zbuf[w, pix] = ZBUF_EMPTY
    z = (float(key) + 0.5) * quantum
    i = pix % width
    j = pix / width
    d = pixel_ray(i, j, ray_coef[w])
    for g in range(occ_prim.shape[0]):
        rect = occ_rect[w, g]
        if i >= rect[0] and i <= rect[2] and j >= rect[1] and j <= rect[3]:
            if occ_zmin[w, g] < z:
                t = ray_primitive(occ_prim[g], occ_origin[w, g], occ_rot[w, g] @ d, occ_size[g])
                if t < z and t < NO_HIT:
                    depth[w, pix] = 0.0
                    return
    depth[w, pix] = z


def _fast_math(kernel: wp.Kernel) -> wp.Kernel:
    """``kernel`` compiled in its own module with CUDA fast math (approximate division and
    square root, denormals flushed); CPU compiles ignore the option."""
    return wp.kernel(kernel.func, name=f"{kernel.key}_fast_math", enable_backward=False, module="unique",
                     module_options={"fast_math": True})  # fmt: skip


# the per-pixel kernels, where nearly all of a frame's arithmetic is (DepthRendererConfig.fast_math)
splat_objects_fast_math = _fast_math(splat_objects)
resolve_fast_math = _fast_math(resolve)
