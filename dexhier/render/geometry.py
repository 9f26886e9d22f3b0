"""Warp device functions: quaternions, screen bounds of boxes and surfels, ray-primitive hits.

All rays start at the camera origin (camera frame) with direction d = (x, y, -1), so the ray
parameter t of a hit *is* its planar depth.
"""

from __future__ import annotations

import warp as wp

# Occluder primitive codes (our own; see occluders.py for the MuJoCo mapping).
PRIM_BOX = 0
PRIM_CAPSULE = 1
PRIM_SPHERE = 2

NO_HIT = 1.0e10


@wp.func
def quat_wxyz_to_mat(q: wp.vec4) -> wp.mat33:
    """Rotation matrix of a (w, x, y, z) quaternion (normalised here)."""
    qn = wp.normalize(q)
    w = qn[0]
    x = qn[1]
    y = qn[2]
    z = qn[3]
    return wp.mat33(
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
        2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
        2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y),
    )  # fmt: skip


@wp.func
def _ratio_bounds(a: float, ea: float, z: float, ez: float) -> wp.vec2:
    """Conservative [lo, hi] of a'/z' over |a' - a| <= ea, |z' - z| <= ez, with z - ez > 0."""
    lo = (a - ea) / (z - ez)
    if a - ea > 0.0:
        lo = (a - ea) / (z + ez)
    hi = (a + ea) / (z + ez)
    if a + ea > 0.0:
        hi = (a + ea) / (z - ez)
    return wp.vec2(lo, hi)


@wp.func
def box_pixel_rect(c: wp.vec3, e: wp.vec3, intr: wp.vec4, width: int, height: int) -> wp.vec4i:
    """Inclusive pixel rectangle (i0, j0, i1, j1) whose centres may see a camera-frame box.

    The box is axis-aligned in the camera frame, centre ``c``, half-extents ``e``. Returns an
    empty rectangle (i0 > i1) when the box is outside the image. A box that reaches behind
    the near plane gets the full image (conservative).
    """
    z = -c[2]
    if z - e[2] <= 1.0e-6:
        return wp.vec4i(0, 0, width - 1, height - 1)
    bx = _ratio_bounds(c[0], e[0], z, e[2])
    by = _ratio_bounds(c[1], e[1], z, e[2])
    u_lo = intr[0] * bx[0] + intr[2]
    u_hi = intr[0] * bx[1] + intr[2]
    v_lo = intr[3] - intr[1] * by[1]
    v_hi = intr[3] - intr[1] * by[0]
    i0 = wp.max(int(wp.ceil(u_lo - 0.5)), 0)
    i1 = wp.min(int(wp.floor(u_hi - 0.5)), width - 1)
    j0 = wp.max(int(wp.ceil(v_lo - 0.5)), 0)
    j1 = wp.min(int(wp.floor(v_hi - 0.5)), height - 1)
    return wp.vec4i(i0, j0, i1, j1)


@wp.func
def cap_pixel_rect(c: wp.vec3, n: wp.vec3, r: float, sag: float, intr: wp.vec4, width: int,
                   height: int) -> wp.vec4i:
    """Pixel rectangle of a surfel: the points within ``r`` of ``c`` on a disk with normal ``n``
    bent back along ``-n`` by at most ``sag`` (0 for a flat disk).

    Such points lie in a cylinder of radius ``r`` about ``n`` spanning ``[-sag, 0]`` along it,
    whose bounding box has half-extents ``r·sqrt(1 - n_k²) + sag/2·|n_k|`` about
    ``c - sag/2·n``: much thinner than the sphere of radius ``r`` for a tilted surfel.
    """
    h = 0.5 * sag
    e = wp.vec3(
        r * wp.sqrt(wp.max(1.0 - n[0] * n[0], 0.0)) + h * wp.abs(n[0]),
        r * wp.sqrt(wp.max(1.0 - n[1] * n[1], 0.0)) + h * wp.abs(n[1]),
        r * wp.sqrt(wp.max(1.0 - n[2] * n[2], 0.0)) + h * wp.abs(n[2]),
    )
    return box_pixel_rect(c - h * n, e, intr, width, height)


@wp.func
def _kept_box(c: wp.vec3, n: wp.vec3, r: float, h: float, clip: wp.vec4, lo: wp.vec3, hi: wp.vec3):
    """``(lo, hi)`` narrowed to the camera-frame box holding what the clip line ``clip`` =
    (m.xyz, delta) keeps of a surfel: [-r, min(delta, r)] along m, [-a, a] along n x m (a = r,
    or the chord's half-length when the line passes beyond the centre) and [-2h, 0] along n."""
    m = wp.vec3(clip[0], clip[1], clip[2])
    if wp.dot(m, m) < 0.5:
        return lo, hi  # no clip line
    top = wp.min(clip[3], r)
    a = r
    if clip[3] < 0.0:
        a = wp.sqrt(wp.max(r * r - clip[3] * clip[3], 0.0))
    t = wp.cross(n, m)
    bc = c + (0.5 * (top - r)) * m - h * n
    hu = 0.5 * (top + r)
    e = wp.vec3(
        hu * wp.abs(m[0]) + a * wp.abs(t[0]) + h * wp.abs(n[0]),
        hu * wp.abs(m[1]) + a * wp.abs(t[1]) + h * wp.abs(n[1]),
        hu * wp.abs(m[2]) + a * wp.abs(t[2]) + h * wp.abs(n[2]),
    )
    return wp.max(lo, bc - e), wp.min(hi, bc + e)


@wp.func
def clipped_cap_pixel_rect(c: wp.vec3, n: wp.vec3, r: float, sag: float, clip0: wp.vec4, clip1: wp.vec4,
                           intr: wp.vec4, width: int, height: int) -> wp.vec4i:
    """:func:`cap_pixel_rect` of a surfel cut by its two clip lines (m.xyz, delta; m = 0 for
    none): the box of the whole surfel intersected with the box of what each line keeps, so a
    disk cut in half at an edge tests about half the pixels."""
    h = 0.5 * sag
    e = wp.vec3(
        r * wp.sqrt(wp.max(1.0 - n[0] * n[0], 0.0)) + h * wp.abs(n[0]),
        r * wp.sqrt(wp.max(1.0 - n[1] * n[1], 0.0)) + h * wp.abs(n[1]),
        r * wp.sqrt(wp.max(1.0 - n[2] * n[2], 0.0)) + h * wp.abs(n[2]),
    )
    lo = c - h * n - e
    hi = c - h * n + e
    lo, hi = _kept_box(c, n, r, h, clip0, lo, hi)
    lo, hi = _kept_box(c, n, r, h, clip1, lo, hi)
    return box_pixel_rect(0.5 * (lo + hi), wp.max(0.5 * (hi - lo), wp.vec3(0.0)), intr, width, height)


@wp.func
def ray_coefficients(intr: wp.vec4) -> wp.vec4:
    """(ax, ay, bx, by) with which pixel (i, j)'s ray is (ax·i + bx, ay·j + by, -1), from the
    intrinsics (fx, fy, cx, cy): computed once per world, so a pixel's ray takes no division."""
    return wp.vec4(1.0 / intr[0], -1.0 / intr[1], (0.5 - intr[2]) / intr[0], (intr[3] - 0.5) / intr[1])


@wp.func
def pixel_ray(i: int, j: int, rc: wp.vec4) -> wp.vec3:
    """Camera-frame direction through the centre of pixel (i, j), scaled so -z = 1, from the
    world's :func:`ray_coefficients` ``rc``."""
    return wp.vec3(rc[0] * float(i) + rc[2], rc[1] * float(j) + rc[3], -1.0)


@wp.func
def ray_box(o: wp.vec3, d: wp.vec3, half: wp.vec3) -> float:
    """Entry parameter of ray o + t d into an axis-aligned box; 0 if o is inside, NO_HIT if none."""
    tmin = float(-NO_HIT)
    tmax = float(NO_HIT)
    for k in range(3):
        if wp.abs(d[k]) < 1.0e-12:
            if wp.abs(o[k]) > half[k]:
                return NO_HIT
        else:
            inv = 1.0 / d[k]
            t1 = (-half[k] - o[k]) * inv
            t2 = (half[k] - o[k]) * inv
            tmin = wp.max(tmin, wp.min(t1, t2))
            tmax = wp.min(tmax, wp.max(t1, t2))
    if tmax < wp.max(tmin, 0.0):
        return NO_HIT
    return wp.max(tmin, 0.0)


@wp.func
def _ray_sphere(o: wp.vec3, d: wp.vec3, s: wp.vec3, r: float) -> float:
    oc = o - s
    a = wp.dot(d, d)
    b = wp.dot(oc, d)
    c = wp.dot(oc, oc) - r * r
    if c <= 0.0:
        return 0.0
    disc = b * b - a * c
    if disc < 0.0 or b > 0.0:
        return NO_HIT
    return (-b - wp.sqrt(disc)) / a


@wp.func
def ray_capsule(o: wp.vec3, d: wp.vec3, r: float, h: float) -> float:
    """Entry parameter into a capsule along local z (radius r, half-length h); 0 if inside."""
    t = wp.min(_ray_sphere(o, d, wp.vec3(0.0, 0.0, h), r), _ray_sphere(o, d, wp.vec3(0.0, 0.0, -h), r))
    a = d[0] * d[0] + d[1] * d[1]
    b = o[0] * d[0] + o[1] * d[1]
    c = o[0] * o[0] + o[1] * o[1] - r * r
    if c <= 0.0 and wp.abs(o[2]) <= h:
        return 0.0
    if a > 1.0e-12:
        disc = b * b - a * c
        if disc >= 0.0:
            tc = (-b - wp.sqrt(disc)) / a
            zc = o[2] + tc * d[2]
            if tc >= 0.0 and wp.abs(zc) <= h:
                t = wp.min(t, tc)
    return t


@wp.func
def ray_primitive(prim: int, o: wp.vec3, d: wp.vec3, size: wp.vec3) -> float:
    """Entry parameter of a ray into an occluder primitive given in its local frame."""
    if prim == PRIM_BOX:
        return ray_box(o, d, size)
    if prim == PRIM_CAPSULE:
        return ray_capsule(o, d, size[0], size[1])
    return _ray_sphere(o, d, wp.vec3(0.0, 0.0, 0.0), size[0])


@wp.func
def camera_half_extents(prim: int, size: wp.vec3, rot: wp.mat33) -> wp.vec3:
    """Half-extents of the camera-frame box that holds a primitive with camera rotation ``rot``."""
    if prim == PRIM_BOX:
        return wp.vec3(
            wp.abs(rot[0, 0]) * size[0] + wp.abs(rot[0, 1]) * size[1] + wp.abs(rot[0, 2]) * size[2],
            wp.abs(rot[1, 0]) * size[0] + wp.abs(rot[1, 1]) * size[1] + wp.abs(rot[1, 2]) * size[2],
            wp.abs(rot[2, 0]) * size[0] + wp.abs(rot[2, 1]) * size[1] + wp.abs(rot[2, 2]) * size[2],
        )
    if prim == PRIM_CAPSULE:  # segment of half-length size[1] along local z, radius size[0]
        return wp.vec3(
            size[0] + size[1] * wp.abs(rot[0, 2]),
            size[0] + size[1] * wp.abs(rot[1, 2]),
            size[0] + size[1] * wp.abs(rot[2, 2]),
        )
    return wp.vec3(size[0], size[0], size[0])
